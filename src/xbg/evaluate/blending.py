"""Behaviour blending (paper §IV-D): random interactions chained in one scene, no resets.

The policy is never reset between interactions; it must notice each new cue and switch.
The simulator builds the chained scene and scores each interaction in it.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Protocol

import numpy as np

from xbg.evaluate.rollout import Outcome, Simulation, drive
from xbg.evaluate.stats import rate_of
from xbg.runtime.gate_config import GateConfig
from xbg.spec.behaviours import INTERACTIVE
from xbg.spec.control import Policy


class SegmentOutcome(Outcome, Protocol):
    """One interaction's outcome and the robot's state when it was asked (see ``SimAdapter``)."""

    start_s: float
    cue_s: float
    arms_from_rest_rad: float
    walking_fraction: float


class BlendingSimulation(Simulation, Protocol):
    def blend_scene(self, behaviours: Sequence[str], seed: int, appearance: str) -> Any:
        """One scene in which the human performs ``behaviours`` one after another."""
        ...

    def score_segments(self) -> list[SegmentOutcome]:
        """One outcome per interaction of the blended scene run since the last reset."""
        ...


def blending_sequence(n_interactions: int, seed: int) -> list[str]:
    """``n_interactions`` behaviours drawn uniformly from the five interactive ones."""
    rng = np.random.default_rng(seed)
    return [INTERACTIVE[i] for i in rng.integers(0, len(INTERACTIVE), n_interactions)]


def run_blending(sim: Any, policy: Policy, *, gate: GateConfig, n_interactions: int, seed: int,
                 appearance: str) -> dict[str, Any]:
    """Run one chained scene; ``{"completed", "total", "fraction", "wilson95", "sequence", "seed"}``.

    ``sequence`` has one row per interaction: its outcome, and the robot's state when asked
    (``arms_from_rest_rad`` at the cue, ``walking_fraction`` over the segment), which show a
    pose or a walk carried over from the interaction before.
    """
    if not hasattr(sim, "blend_scene"):
        raise NotImplementedError(f"{type(sim).__name__} cannot build a chained (blending) scene")
    sequence = blending_sequence(n_interactions, seed)
    scene = sim.blend_scene(sequence, seed, appearance)
    drive(sim, policy, scene, gate=gate)
    outcomes = sim.score_segments()
    if len(outcomes) != len(sequence):
        raise ValueError(f"blended scene scored {len(outcomes)} interactions, expected {len(sequence)}")
    rate = rate_of([o.success for o in outcomes]).to_json()
    return {
        "completed": rate["successes"],
        "total": rate["trials"],
        "fraction": rate["rate"],
        "wilson95": rate["wilson95"],
        "seed": seed,
        "policy": policy.name,
        "sequence": [
            {"behaviour": b, "success": bool(o.success), "reason": str(o.reason), "response_time_s": o.response_time_s,
             "detail": str(o.detail), "start_s": o.start_s, "cue_s": o.cue_s, "arms_from_rest_rad": o.arms_from_rest_rad,
             "walking_fraction": o.walking_fraction}
            for b, o in zip(sequence, outcomes, strict=True)
        ],
    }
