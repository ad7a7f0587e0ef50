"""Wilson intervals against published values and scipy; rate and time summaries."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.stats import binomtest

from xbg.evaluate.stats import Rate, rate_of, time_summary, wilson_interval


@pytest.mark.parametrize(
    ("successes", "trials", "lo", "hi"),
    [
        (0, 10, 0.0, 0.2775),  # Wilson's classic 0/10 upper bound
        (10, 10, 0.7225, 1.0),
        (5, 10, 0.2366, 0.7634),
        (16, 30, 0.3614, 0.6977),  # the paper's 53 % handshake over 30 trials
        (28, 30, 0.7868, 0.9815),  # the paper's 93 % walk over 30 trials
    ],
)
def test_wilson_known_values(successes: int, trials: int, lo: float, hi: float) -> None:
    got_lo, got_hi = wilson_interval(successes, trials)
    assert got_lo == pytest.approx(lo, abs=1e-4)
    assert got_hi == pytest.approx(hi, abs=1e-4)


@given(st.integers(1, 200).flatmap(lambda n: st.tuples(st.integers(0, n), st.just(n))))
def test_wilson_matches_scipy_and_contains_rate(pair: tuple[int, int]) -> None:
    successes, trials = pair
    lo, hi = wilson_interval(successes, trials)
    ref = binomtest(successes, trials).proportion_ci(method="wilson")
    assert lo == pytest.approx(float(ref.low), abs=1e-9)
    assert hi == pytest.approx(float(ref.high), abs=1e-9)
    assert 0.0 <= lo <= successes / trials <= hi <= 1.0


def test_wilson_rejects_impossible_counts() -> None:
    with pytest.raises(ValueError):
        wilson_interval(11, 10)
    assert wilson_interval(0, 0) == (0.0, 1.0)


def test_rate_json() -> None:
    r = rate_of([True, False, True, True])
    assert r == Rate(successes=3, trials=4)
    js = r.to_json()
    assert js["rate"] == 0.75
    assert js["wilson95"] == list(wilson_interval(3, 4))
    assert Rate(successes=0, trials=0).rate is None


def test_time_summary_ignores_missing() -> None:
    s = time_summary([1.0, None, 3.0, 2.0, math.nan])
    assert s["n"] == 3 and s["missing"] == 2
    assert s["median"] == 2.0 and s["mean"] == 2.0
    assert s["min"] == 1.0 and s["max"] == 3.0
    assert s["p90"] == pytest.approx(2.8)
    assert time_summary([None])["mean"] is None
