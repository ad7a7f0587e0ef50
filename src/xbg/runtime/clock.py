"""Time for the control loop: an injectable monotonic clock and the one pacing object.

The loop, the watchdogs and the recorder all read ``Clock.now_s()``; tests pass a
``FakeClock`` and advance it explicitly, so no wall-clock sleep ever decides a test
(docs/safety.md R-27).
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Protocol

import numpy as np

STAGES: tuple[str, ...] = ("read", "preprocess", "inference", "gate", "write")
"""Per-tick stages whose durations the pacer records."""


class Clock(Protocol):
    """A monotonic clock in seconds that can also wait."""

    def now_s(self) -> float: ...

    def sleep_until(self, t_s: float) -> None: ...


class MonotonicClock:
    """The process's monotonic clock (``time.monotonic``)."""

    def now_s(self) -> float:
        return time.monotonic()

    def sleep_until(self, t_s: float) -> None:
        remaining = t_s - time.monotonic()
        if remaining > 0:
            time.sleep(remaining)


class FakeClock:
    """A clock that only moves when told: ``advance(dt_s)`` or ``sleep_until``.

    The simulator's clock too: under ``Pacer`` it advances exactly one period per tick (the
    pacer sleeps until the next slot and nothing else moves it), so a simulated trial's
    outcome does not depend on how fast the computer runs it."""

    def __init__(self, start_s: float = 0.0) -> None:
        self.t_s = float(start_s)

    def now_s(self) -> float:
        return self.t_s

    def advance(self, dt_s: float) -> None:
        self.t_s += float(dt_s)

    def set(self, t_s: float) -> None:
        """Jump to ``t_s`` (may go backwards: used to inject clock faults)."""
        self.t_s = float(t_s)

    def sleep_until(self, t_s: float) -> None:
        self.t_s = max(self.t_s, float(t_s))


@dataclass(frozen=True, kw_only=True)
class PacerConfig:
    rate_hz: float = 30.0
    history: int = 4096
    """Ticks kept for the latency/period percentiles (a ring; older ticks are dropped)."""

    def __post_init__(self) -> None:
        if not self.rate_hz > 0:
            raise ValueError(f"rate_hz must be positive, got {self.rate_hz}")

    @property
    def period_s(self) -> float:
        return 1.0 / self.rate_hz


class Pacer:
    """Fixed-rate pacing with overrun accounting and per-stage timings.

    Usage per tick: ``tick_start = pacer.begin()``, stages inside ``with pacer.stage(name)``,
    then ``pacer.end()`` which sleeps to the next slot. A tick that ends after its slot is
    an overrun; the schedule then restarts from now instead of bursting to catch up.
    """

    def __init__(self, clock: Clock, config: PacerConfig | None = None) -> None:
        self.clock = clock
        self.config = config or PacerConfig()
        self.ticks = 0
        self.overruns = 0
        self.consecutive_overruns = 0
        self._next_s: float | None = None
        self._tick_start_s = 0.0
        self._last_start_s: float | None = None
        n = self.config.history
        self._latency_s = np.zeros(n)
        self._period_s = np.zeros(n)
        self._stage_s = {name: np.zeros(n) for name in STAGES}
        self._current: dict[str, float] = {}

    def begin(self) -> float:
        """Start a tick; returns its start time on the clock."""
        now = self.clock.now_s()
        if self._next_s is None:
            self._next_s = now
        if self._last_start_s is not None and self.ticks > 0:
            self._period_s[(self.ticks - 1) % self.config.history] = now - self._last_start_s
        self._last_start_s = now
        self._tick_start_s = now
        self._current = dict.fromkeys(STAGES, 0.0)
        return now

    @contextmanager
    def stage(self, name: str) -> Iterator[None]:
        """Time one stage of the current tick (accumulates if entered twice)."""
        start = self.clock.now_s()
        try:
            yield
        finally:
            self._current[name] = self._current.get(name, 0.0) + self.clock.now_s() - start

    def elapsed_s(self) -> float:
        """Seconds since the current tick began."""
        return self.clock.now_s() - self._tick_start_s

    def end(self) -> bool:
        """Finish the tick and wait for the next slot. Returns True if the tick overran."""
        assert self._next_s is not None, "end() before begin()"
        now = self.clock.now_s()
        i = self.ticks % self.config.history
        self._latency_s[i] = now - self._tick_start_s
        for name in STAGES:
            self._stage_s[name][i] = self._current.get(name, 0.0)
        self.ticks += 1
        self._next_s += self.config.period_s
        overran = now > self._next_s
        if overran:
            self.overruns += 1
            self.consecutive_overruns += 1
            self._next_s = now  # restart the schedule: never burst to catch up
        else:
            self.consecutive_overruns = 0
            self.clock.sleep_until(self._next_s)
        return overran

    def summary(self) -> dict[str, float]:
        """Tick latency and period percentiles in ms, rate in Hz, overrun count."""
        n = min(self.ticks, self.config.history)
        out: dict[str, float] = {"ticks": float(self.ticks), "overruns": float(self.overruns)}
        if n == 0:
            return out
        lat = self._latency_s[:n] * 1e3
        out |= {"latency_p50_ms": float(np.percentile(lat, 50)), "latency_p99_ms": float(np.percentile(lat, 99))}
        m = min(self.ticks - 1, self.config.history)
        if m > 0:
            period = self._period_s[:m]
            out["rate_hz"] = float(1.0 / np.mean(period)) if np.mean(period) > 0 else float("inf")
            out["period_p99_ms"] = float(np.percentile(period * 1e3, 99))
        for name in STAGES:
            out[f"{name}_p50_ms"] = float(np.percentile(self._stage_s[name][:n] * 1e3, 50))
        return out
