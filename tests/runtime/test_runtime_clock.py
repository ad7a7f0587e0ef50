"""Pacer: exact pacing and overrun accounting on a fake clock."""

from __future__ import annotations

import pytest

from xbg.runtime.clock import FakeClock, Pacer, PacerConfig


def test_fixed_rate_ticks_land_on_the_grid() -> None:
    clock = FakeClock(10.0)
    pacer = Pacer(clock, PacerConfig(rate_hz=30.0))
    starts = []
    for _ in range(90):
        starts.append(pacer.begin())
        with pacer.stage("inference"):
            clock.advance(0.010)
        assert not pacer.end()
    assert starts[-1] == pytest.approx(10.0 + 89 / 30.0, abs=1e-9)
    s = pacer.summary()
    assert s["overruns"] == 0 and s["rate_hz"] == pytest.approx(30.0, rel=1e-6)
    assert s["inference_p50_ms"] == pytest.approx(10.0) and s["latency_p99_ms"] == pytest.approx(10.0)


def test_overrun_is_counted_and_schedule_restarts_without_burst() -> None:
    clock = FakeClock(0.0)
    pacer = Pacer(clock, PacerConfig(rate_hz=30.0))
    starts = []
    for k in range(6):
        starts.append(pacer.begin())
        clock.advance(0.100 if k == 2 else 0.001)
        pacer.end()
    assert pacer.overruns == 1
    # after the 100 ms tick the next one starts at once, then the 30 Hz grid resumes from there
    assert starts[3] == pytest.approx(starts[2] + 0.100)
    assert starts[4] == pytest.approx(starts[3] + 1 / 30.0)


def test_consecutive_overruns_reset_on_a_good_tick() -> None:
    clock = FakeClock(0.0)
    pacer = Pacer(clock)
    for slow in (True, True, True, False):
        pacer.begin()
        clock.advance(0.05 if slow else 0.001)
        pacer.end()
        if slow:
            assert pacer.consecutive_overruns > 0
    assert pacer.consecutive_overruns == 0 and pacer.overruns == 3


def test_rate_must_be_positive() -> None:
    with pytest.raises(ValueError):
        PacerConfig(rate_hz=0.0)
