"""One closed-loop trial's result: what the evaluator keeps after scoring a rollout."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

SUCCESS = "success"
FAILURE_REASONS: tuple[str, ...] = (
    "no_response",
    "wrong_behaviour",
    "incomplete",
    "dropped_payload",
    "false_trigger",
    "late",
)
"""The failure reasons the paper distinguishes (§IV-B), false triggers on idle scenes, and
``late`` (the right response, more than the simulator's deadline after the cue)."""


@dataclass(frozen=True, kw_only=True)
class TrialResult:
    """Scored outcome of one trial.

    ``reason`` is ``"success"`` or one of ``FAILURE_REASONS`` (a simulator predicate may
    report a more specific string; it is kept verbatim). ``response_time_s`` is the time
    from the human's cue to the robot's first correct response, ``None`` if it never
    responded. ``detail`` says why a trial failed, in the predicate's numbers ("" on success,
    and in reports written before it existed). ``frames`` holds a few head-camera
    thumbnails, u8 (h, w, 3) RGB, for the report's frame strip; empty when not recorded.
    ``belief`` is what the network's behaviour head read in the trial
    (``xbg.evaluate.belief.BeliefLog.summary``), None for policies without one. ``measures``
    are the simulator's continuous measures of how it was carried out (``xbg.sim.measures``:
    ``palm_swing_m``, ``palm_reversals``, ``handshake_gap_m``, ``farthest_follow_m``,
    ``carry_shoulder_pitch_deg``, ``walked_m``, those that apply).
    """

    behaviour: str
    seed: int
    success: bool
    reason: str
    response_time_s: float | None
    duration_s: float
    policy: str
    appearance: str = "heldout"
    detail: str = ""
    belief: dict[str, Any] | None = field(default=None, repr=False)
    measures: dict[str, float] = field(default_factory=dict)
    frames: tuple[np.ndarray, ...] = field(default=(), repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.success != (self.reason == SUCCESS):
            raise ValueError(f"trial {self.behaviour}/{self.seed}: success={self.success} but reason={self.reason!r}")

    def to_json(self) -> dict[str, Any]:
        """The per-trial row of the report (frames are not serialised into the JSON)."""
        return {
            "behaviour": self.behaviour,
            "seed": self.seed,
            "success": self.success,
            "reason": self.reason,
            "response_time_s": self.response_time_s,
            "duration_s": self.duration_s,
            "policy": self.policy,
            "appearance": self.appearance,
            "detail": self.detail,
            "belief": self.belief,
            "measures": self.measures,
        }
