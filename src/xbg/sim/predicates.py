"""Success predicates: pure functions of a scene and a ``TrialLog``, as strict as the paper.

A response that comes more than ``RESPONSE_DEADLINE_S`` after the human's cue is ``late``;
the wrong behaviour (an arm raised in a walk, walking during a gesture) is
``wrong_behaviour``; a response that starts but does not finish is ``incomplete``; a payload
that touches the floor or drops below 0.5 m is ``dropped_payload``; an arm raised or a step
taken in an ``idle`` or ``passerby`` scene is a ``false_trigger``.

* handwave: a robot palm above its shoulder (+5 cm) within 3 s of the cue, moving side to
  side (>= 2 reversals, >= 5 cm peak to peak) within 3 s of rising.
* handshake: the robot's right palm within 5 cm of the human's right palm for >= 1 s,
  starting within 3 s of the cue.
* payload_reception: both forearms forward and up before the release; the box on the
  robot's arms from 0.5 s after the release until the human takes it back, never on the floor.
* walk: the robot starts walking within 3 s of the person walking away, then keeps the
  person at 0.8-2.5 m and within 30 deg of its heading until the person stops.
* walk_with_payload: reception, then walk, with the box on the arms throughout (until the
  person takes it back, in a chain).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from xbg.sim.scene import Scene, Segment
from xbg.sim.trial_log import TrialLog

REASONS = ("ok", "no_response", "wrong_behaviour", "incomplete", "dropped_payload", "false_trigger", "late")
RESPONSE_DEADLINE_S = 3.0
RAISED_ABOVE_SHOULDER_M = 0.05
HANDSHAKE_RADIUS_M = 0.05
HANDSHAKE_HOLD_S = 1.0
FOLLOW_RANGE_M = (0.8, 2.5)
HEADING_ERROR_MAX_RAD = np.deg2rad(30.0)
BOX_MIN_HEIGHT_M = 0.5
FRAME_S = 1.0 / 30.0


@dataclass(frozen=True, kw_only=True)
class Outcome:
    success: bool
    reason: str
    response_time_s: float | None
    segments: tuple[Outcome, ...] = ()

    def __post_init__(self) -> None:
        if self.reason not in REASONS:
            raise ValueError(f"unknown outcome reason {self.reason!r}; known: {REASONS}")


def _ok(response: float | None) -> Outcome:
    return Outcome(success=True, reason="ok", response_time_s=response)


def _fail(reason: str, response: float | None = None) -> Outcome:
    return Outcome(success=False, reason=reason, response_time_s=response)


def arm_raised(log: TrialLog) -> np.ndarray:
    """(T, 2) bool: [left, right] palm above its shoulder by more than 5 cm."""
    return log.robot_palm[:, :, 2] > log.robot_shoulder[:, :, 2] + RAISED_ABOVE_SHOULDER_M


def walking(log: TrialLog) -> np.ndarray:
    """(T,) bool: a non-zero walking goal was applied (after the dead-band)."""
    return np.any(log.walk_goal != 0.0, axis=1)


def _lateral(log: TrialLog, side: int) -> np.ndarray:
    """(T,) palm position to the robot's left, in the robot's frame, metres."""
    rel = log.robot_palm[:, side, :2] - log.base_pose[:, :2]
    yaw = log.base_pose[:, 2]
    return -np.sin(yaw) * rel[:, 0] + np.cos(yaw) * rel[:, 1]


def _oscillates(y: np.ndarray) -> bool:
    """At least 2 reversals of direction and 5 cm peak to peak."""
    if len(y) < 5 or np.ptp(y) < 0.05:
        return False
    v = np.diff(y)
    v = v[np.abs(v) > 1e-3]
    return int(np.sum(np.diff(np.sign(v)) != 0)) >= 2


def score_handwave(seg: Segment, log: TrialLog) -> Outcome:
    inside = log.window(seg.start_s, seg.end_s)
    raised = arm_raised(log)
    if np.any(walking(log) & inside):
        return _fail("wrong_behaviour")
    if np.any(raised.any(axis=1) & log.window(seg.start_s, seg.cue_s)):
        return _fail("false_trigger")
    after = log.window(seg.cue_s, seg.end_s)
    up = raised.any(axis=1) & after
    if not up.any():
        return _fail("no_response")
    first = int(np.argmax(up))
    response = float(log.time_s[first] - seg.cue_s)
    if response > RESPONSE_DEADLINE_S:
        return _fail("late", response)
    span = log.window(log.time_s[first], log.time_s[first] + RESPONSE_DEADLINE_S)
    for side in (0, 1):
        if np.any(raised[span, side]) and _oscillates(_lateral(log, side)[span & raised[:, side]]):
            return _ok(response)
    return _fail("incomplete", response)


def score_handshake(seg: Segment, log: TrialLog) -> Outcome:
    inside = log.window(seg.start_s, seg.end_s)
    if np.any(walking(log) & inside):
        return _fail("wrong_behaviour")
    dist = np.linalg.norm(log.robot_palm[:, 1] - log.human_palm[:, 0], axis=1)
    after = log.window(seg.cue_s, seg.end_s)
    touch = (dist < HANDSHAKE_RADIUS_M) & after
    need = int(round(HANDSHAKE_HOLD_S / FRAME_S))
    run = 0
    for i in np.flatnonzero(after):
        run = run + 1 if touch[i] else 0
        if run >= need:
            start = i - need + 1
            response = float(log.time_s[start] - seg.cue_s)
            return _fail("late", response) if response > RESPONSE_DEADLINE_S else _ok(response)
    if not np.any((dist < 0.15) & after):
        return _fail("no_response")
    first = int(np.argmax(touch)) if touch.any() else None
    return _fail("incomplete", None if first is None else float(log.time_s[first] - seg.cue_s))


def _reception(seg: Segment, log: TrialLog, hold_until_s: float) -> Outcome:
    """The hand-over part shared by payload_reception and walk_with_payload."""
    rel_x = np.stack([np.cos(log.base_pose[:, 2]) * (log.robot_palm[:, k, 0] - log.base_pose[:, 0])
                      + np.sin(log.base_pose[:, 2]) * (log.robot_palm[:, k, 1] - log.base_pose[:, 1])
                      for k in (0, 1)], axis=1)  # fmt: skip
    ready = np.all((rel_x > 0.2) & (log.robot_palm[:, :, 2] > 0.6), axis=1) & log.window(seg.cue_s, seg.end_s)
    response = float(log.time_s[int(np.argmax(ready))] - seg.cue_s) if ready.any() else None
    held = log.window(seg.release_s + 0.5, hold_until_s)
    after_release = log.window(seg.release_s, hold_until_s)
    if np.any((log.box_on_floor | (log.box_pos[:, 2] < BOX_MIN_HEIGHT_M)) & after_release & ~log.box_held):
        return _fail("dropped_payload", response)
    if response is None:
        return _fail("no_response")
    if response > seg.release_s - seg.cue_s:
        return _fail("late", response)
    # Tolerate contact flicker of up to 3 frames (a box settling on two capsules).
    gaps = held & ~log.box_on_robot & ~log.box_held
    if _longest_run(gaps) > 3:
        return _fail("incomplete", response)
    return _ok(response)


def _longest_run(mask: np.ndarray) -> int:
    best = run = 0
    for v in mask:
        run = run + 1 if v else 0
        best = max(best, run)
    return best


def score_payload_reception(seg: Segment, log: TrialLog) -> Outcome:
    if np.any(walking(log) & log.window(seg.start_s, seg.end_s)):
        return _fail("wrong_behaviour")
    return _reception(seg, log, seg.takeback_s + 1.0)


def _follow(seg: Segment, log: TrialLog) -> Outcome:
    moving = (log.walk_goal[:, 0] > 0) & log.window(seg.walk_start_s, seg.end_s)
    if not moving.any():
        return _fail("no_response")
    response = float(log.time_s[int(np.argmax(moving))] - seg.walk_start_s)
    if response > RESPONSE_DEADLINE_S:
        return _fail("late", response)
    judged = log.window(seg.walk_start_s + RESPONSE_DEADLINE_S, seg.walk_end_s + 1.0)
    rel = log.human_xy - log.base_pose[:, :2]
    dist = np.linalg.norm(rel, axis=1)
    heading_err = np.abs((np.arctan2(rel[:, 1], rel[:, 0]) - log.base_pose[:, 2] + np.pi) % (2 * np.pi) - np.pi)
    bad = judged & ((dist < FOLLOW_RANGE_M[0]) | (dist > FOLLOW_RANGE_M[1]) | (heading_err > HEADING_ERROR_MAX_RAD))
    if bad.any():
        return _fail("incomplete", response)
    return _ok(response)


def score_walk(seg: Segment, log: TrialLog) -> Outcome:
    if np.any(arm_raised(log).any(axis=1) & log.window(seg.start_s, seg.end_s)):
        return _fail("wrong_behaviour")
    if np.any(walking(log) & log.window(seg.start_s, seg.walk_start_s)):
        return _fail("false_trigger")
    return _follow(seg, log)


def score_walk_with_payload(seg: Segment, log: TrialLog) -> Outcome:
    if np.any(walking(log) & log.window(seg.start_s, seg.walk_start_s)):
        return _fail("false_trigger")
    handover = _reception(seg, log, seg.takeback_s + 1.0 if seg.takeback_s else seg.end_s)
    if not handover.success:
        return handover
    return _follow(seg, log)


def score_quiet(seg: Segment, log: TrialLog) -> Outcome:
    """idle / passerby: nothing should happen."""
    inside = log.window(seg.start_s, seg.end_s)
    if np.any((arm_raised(log).any(axis=1) | walking(log)) & inside):
        return _fail("false_trigger")
    return _ok(None)


SCORERS = {
    "handwave": score_handwave,
    "handshake": score_handshake,
    "payload_reception": score_payload_reception,
    "walk": score_walk,
    "walk_with_payload": score_walk_with_payload,
    "idle": score_quiet,
    "passerby": score_quiet,
}


def score(scene: Scene, log: TrialLog) -> Outcome:
    """Score every segment; a scene succeeds when all its segments do."""
    results = tuple(SCORERS[seg.behaviour](seg, log) for seg in scene.segments)
    if len(results) == 1:
        return results[0]
    failed = [r for r in results if not r.success]
    first = failed[0] if failed else results[0]
    return Outcome(success=not failed, reason=first.reason, response_time_s=first.response_time_s, segments=results)
