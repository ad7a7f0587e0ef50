"""Learning-rate schedules are pure functions of the step."""

from __future__ import annotations

import math

import pytest

from xbg.train.schedule import scheduled_lr


def test_constant_is_the_base_rate_at_every_step() -> None:
    assert {scheduled_lr(3e-4, schedule="constant", step=s, total_steps=10) for s in (0, 5, 10, 99)} == {3e-4}


def test_cosine_anneals_from_the_base_rate_to_zero() -> None:
    lrs = [scheduled_lr(1e-3, schedule="cosine", step=s, total_steps=100) for s in range(101)]
    assert lrs[0] == 1e-3
    assert math.isclose(lrs[50], 0.5e-3, rel_tol=1e-12)
    assert lrs[100] == pytest.approx(0.0, abs=1e-18)
    assert all(a >= b for a, b in zip(lrs, lrs[1:], strict=False))
    assert scheduled_lr(1e-3, schedule="cosine", step=150, total_steps=100) == lrs[100]  # past the end


def test_an_unknown_schedule_is_refused() -> None:
    with pytest.raises(ValueError, match="linear"):
        scheduled_lr(1e-3, schedule="linear", step=0, total_steps=10)
