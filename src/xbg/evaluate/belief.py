"""What the network believed it saw: its behaviour head's per-frame reading, kept per trial.

A network trained with ``behaviour_weight > 0`` has a linear head that classifies each
frame's fused image features into ``BEHAVIOURS`` (the scene's behaviour is every frame's
label, cue or not). The runner evaluates it on every new frame (``latest_belief``); a trial
keeps the readings at 10 Hz and the behaviour read most after the scene's cue (highest mean
probability), so a failure can be told apart as "saw the wrong behaviour" or "saw the right
one and moved wrongly", and the report counts, per scene type, what its trials were read as.

The head is an auxiliary: the joint and walking outputs do not pass through it, so its
reading is evidence of what the shared image features encode, not of what the LSTM decided.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from xbg.evaluate.trial import TrialResult
from xbg.spec.behaviours import BEHAVIOURS
from xbg.spec.timing import TIMING

TRACE_HZ = 10.0
"""Readings kept per second of a trial (the window's step rate)."""


@dataclass
class BeliefLog:
    """Readings of one trial: ``add`` on every tick, kept at ``TRACE_HZ``."""

    times_s: list[float] = field(default_factory=list)
    probs: list[np.ndarray] = field(default_factory=list)

    def add(self, time_s: float, belief: np.ndarray | None) -> None:
        if belief is None:
            return
        if len(belief) != len(BEHAVIOURS):
            raise ValueError(f"a behaviour belief has {len(belief)} classes, expected {len(BEHAVIOURS)} ({', '.join(BEHAVIOURS)})")
        # Half a camera period of slack: 30 Hz stamps land on the 10 Hz grid up to rounding.
        if self.times_s and time_s < self.times_s[-1] + 1.0 / TRACE_HZ - 0.5 / TIMING.camera_hz:
            return
        self.times_s.append(float(time_s))
        self.probs.append(np.asarray(belief, np.float64))

    def summary(self, *, read_from_s: float = 0.0) -> dict[str, Any] | None:
        """``{"read_as", "read_from_s", "mean": {behaviour: p}, "trace": {...}}``, or None when
        nothing was read.

        ``read_as`` and ``mean`` are over the readings from ``read_from_s`` on (the scene's
        cue: before it every scene shows a person approaching or standing, which no reading
        can tell apart), all readings if none is that late. ``trace`` keeps every reading,
        one space-separated string per key (a report of 200 trials stays a few hundred kB,
        one line per behaviour): ``times_s`` the stamps [s], then per behaviour its
        probability in whole percent; ``trace_arrays`` parses it back.
        """
        if not self.probs:
            return None
        p = np.stack(self.probs)
        late = np.asarray(self.times_s) >= read_from_s
        mean = p[late].mean(axis=0) if late.any() else p.mean(axis=0)
        trace = {"times_s": " ".join(f"{t:.3f}" for t in self.times_s)}
        trace.update({b: " ".join(str(int(v)) for v in np.rint(100 * p[:, i])) for i, b in enumerate(BEHAVIOURS)})
        return {
            "read_as": BEHAVIOURS[int(np.argmax(mean))],
            "read_from_s": round(float(read_from_s), 3),
            "mean": {b: round(float(m), 3) for b, m in zip(BEHAVIOURS, mean, strict=True)},
            "trace": trace,
        }


def trace_arrays(belief: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """A trial's ``belief`` summary -> (times_s (n,), probabilities (n, len(BEHAVIOURS)) in [0, 1])."""
    trace = belief["trace"]
    times = np.array(trace["times_s"].split(), np.float64)
    p = np.stack([np.array(trace[b].split(), np.float64) / 100.0 for b in BEHAVIOURS], axis=1)
    return times, p


def read_as_counts(trials: Sequence[TrialResult]) -> dict[str, dict[str, int]] | None:
    """``{scene behaviour: {behaviour read: trials}}`` over trials with a belief, scene types
    and readings in ``BEHAVIOURS`` order; None when no trial has one."""
    counts: dict[str, dict[str, int]] = {}
    for t in trials:
        if t.belief is not None:
            row = counts.setdefault(t.behaviour, {})
            row[t.belief["read_as"]] = row.get(t.belief["read_as"], 0) + 1
    if not counts:
        return None
    order = sorted(counts, key=lambda b: BEHAVIOURS.index(b) if b in BEHAVIOURS else len(BEHAVIOURS))
    return {b: {r: counts[b][r] for r in BEHAVIOURS if r in counts[b]} for b in order}
