"""Success-rate statistics: Wilson score intervals, rates and time-to-response summaries.

Closed-loop trials are Bernoulli draws, and 10 or 30 of them (the paper's counts) leave
wide uncertainty. The Wilson interval is used rather than the normal approximation because
it stays inside [0, 1] and is informative at 0/n and n/n, which the paper reports often.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

Z_95 = 1.959963984540054
"""Two-sided 95 % standard-normal quantile."""


def wilson_interval(successes: int, trials: int, *, z: float = Z_95) -> tuple[float, float]:
    """Wilson score interval ``(lo, hi)`` for ``successes`` out of ``trials``.

    ``trials == 0`` gives the uninformative ``(0.0, 1.0)``.
    """
    if trials < 0 or successes < 0 or successes > trials:
        raise ValueError(f"need 0 <= successes <= trials, got {successes}/{trials}")
    if trials == 0:
        return 0.0, 1.0
    p = successes / trials
    z2 = z * z
    denom = 1.0 + z2 / trials
    centre = (p + z2 / (2 * trials)) / denom
    half = z / denom * math.sqrt(p * (1 - p) / trials + z2 / (4 * trials * trials))
    # At 0/n the exact lower bound is 0 and at n/n the upper is 1; floats land a hair off.
    lo = 0.0 if successes == 0 else max(0.0, centre - half)
    hi = 1.0 if successes == trials else min(1.0, centre + half)
    return lo, hi


@dataclass(frozen=True, kw_only=True)
class Rate:
    """``successes`` out of ``trials`` with its 95 % Wilson interval."""

    successes: int
    trials: int

    @property
    def rate(self) -> float | None:
        return self.successes / self.trials if self.trials else None

    @property
    def wilson95(self) -> tuple[float, float]:
        return wilson_interval(self.successes, self.trials)

    def to_json(self) -> dict[str, object]:
        lo, hi = self.wilson95
        return {"successes": self.successes, "trials": self.trials, "rate": self.rate, "wilson95": [lo, hi]}


def rate_of(outcomes: Sequence[bool]) -> Rate:
    return Rate(successes=sum(bool(o) for o in outcomes), trials=len(outcomes))


def time_summary(times_s: Sequence[float | None]) -> dict[str, float | int | None]:
    """Summary of response times in seconds; ``None`` entries (no response) are counted apart.

    Returns ``n`` (responses with a time), ``missing``, ``mean``, ``median``, ``p90``,
    ``min``, ``max`` (seconds; ``None`` when there is no time at all).
    """
    values = sorted(float(t) for t in times_s if t is not None and math.isfinite(t))
    missing = len(times_s) - len(values)
    if not values:
        return {"n": 0, "missing": missing, "mean": None, "median": None, "p90": None, "min": None, "max": None}
    return {
        "n": len(values),
        "missing": missing,
        "mean": sum(values) / len(values),
        "median": _quantile(values, 0.5),
        "p90": _quantile(values, 0.9),
        "min": values[0],
        "max": values[-1],
    }


def _quantile(sorted_values: Sequence[float], q: float) -> float:
    """Linear-interpolation quantile (numpy's default) of an already sorted sequence."""
    pos = q * (len(sorted_values) - 1)
    lo = math.floor(pos)
    hi = min(lo + 1, len(sorted_values) - 1)
    return sorted_values[lo] + (sorted_values[hi] - sorted_values[lo]) * (pos - lo)
