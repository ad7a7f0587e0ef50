"""Success predicates: pure functions of a scene and a ``TrialLog``, as strict as the paper.

A response that comes more than ``RESPONSE_DEADLINE_S`` after the human's cue is ``late``;
the wrong behaviour (an arm raised in a walk, walking during a gesture) is
``wrong_behaviour``; a response that starts but does not finish is ``incomplete``; a payload
that touches the floor or drops below 0.5 m is ``dropped_payload``; an arm raised or a step
taken in an ``idle`` or ``passerby`` scene is a ``false_trigger``. Each failure carries a
``detail``: what was measured against which threshold, and when (episode seconds).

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

import dataclasses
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
HANDSHAKE_HOLD_FRAMES = int(round(HANDSHAKE_HOLD_S / FRAME_S))


@dataclass(frozen=True, kw_only=True)
class Outcome:
    success: bool
    reason: str
    response_time_s: float | None
    segments: tuple[Outcome, ...] = ()
    detail: str = ""
    """Why it failed, in numbers (e.g. "walking at 3.3 s in the handwave scene"); "" on success."""

    def __post_init__(self) -> None:
        if self.reason not in REASONS:
            raise ValueError(f"unknown outcome reason {self.reason!r}; known: {REASONS}")


def _ok(response: float | None) -> Outcome:
    return Outcome(success=True, reason="ok", response_time_s=response)


def _fail(reason: str, detail: str, response: float | None = None) -> Outcome:
    return Outcome(success=False, reason=reason, response_time_s=response, detail=detail)


def _first_s(log: TrialLog, mask: np.ndarray) -> float:
    """Time of the first frame of a non-empty ``mask`` (T,)."""
    return float(log.time_s[int(np.argmax(mask))])


def _late(response: float, what: str, since: str = "the cue") -> Outcome:
    return _fail("late", f"{what} {response:.1f} s after {since} (deadline {RESPONSE_DEADLINE_S:.0f} s)", response)


def _walked(log: TrialLog, mask: np.ndarray, when: str) -> str:
    return f"walking at {_first_s(log, mask):.1f} s {when}"


def _raised(log: TrialLog, mask: np.ndarray, when: str) -> str:
    return f"arm raised at {_first_s(log, mask):.1f} s {when}"


def _walking_in(seg: Segment, log: TrialLog) -> Outcome | None:
    """``wrong_behaviour`` if the robot walked during ``seg`` (a gesture or a hand-over)."""
    walked = walking(log) & log.window(seg.start_s, seg.end_s)
    return _fail("wrong_behaviour", _walked(log, walked, f"in the {seg.behaviour} scene")) if walked.any() else None


def arm_raised(log: TrialLog) -> np.ndarray:
    """(T, 2) bool: [left, right] palm above its shoulder by more than 5 cm."""
    return log.robot_palm[:, :, 2] > log.robot_shoulder[:, :, 2] + RAISED_ABOVE_SHOULDER_M


def walking(log: TrialLog) -> np.ndarray:
    """(T,) bool: a non-zero walking goal was applied."""
    return np.any(log.walk_goal != 0.0, axis=1)


def palm_lateral_m(log: TrialLog, side: int) -> np.ndarray:
    """(T,) palm position to the robot's left, in the robot's frame, metres."""
    rel = log.robot_palm[:, side, :2] - log.base_pose[:, :2]
    yaw = log.base_pose[:, 2]
    return -np.sin(yaw) * rel[:, 0] + np.cos(yaw) * rel[:, 1]


def reversals(y: np.ndarray) -> int:
    """Changes of direction of a path ``y`` (T,) [m], ignoring steps under 1 mm (noise)."""
    v = np.diff(y)
    v = v[np.abs(v) > 1e-3]
    return int(np.sum(np.diff(np.sign(v)) != 0))


def _oscillates(y: np.ndarray) -> bool:
    """At least 2 reversals of direction and 5 cm peak to peak."""
    if len(y) < 5 or np.ptp(y) < 0.05:
        return False
    return reversals(y) >= 2


def raised_palm_paths(log: TrialLog, first: int) -> list[np.ndarray]:
    """Per side, the raised palm's lateral positions (m, robot frame) in the 3 s after frame
    ``first``, the first frame a palm was raised: what a wave is judged on."""
    raised = arm_raised(log)
    span = log.window(log.time_s[first], log.time_s[first] + RESPONSE_DEADLINE_S)
    return [palm_lateral_m(log, side)[span & raised[:, side]] for side in (0, 1)]


def score_handwave(seg: Segment, log: TrialLog) -> Outcome:
    if (wrong := _walking_in(seg, log)) is not None:
        return wrong
    raised = arm_raised(log)
    before = raised.any(axis=1) & log.window(seg.start_s, seg.cue_s)
    if before.any():
        return _fail("false_trigger", _raised(log, before, f"before the cue at {seg.cue_s:.1f} s"))
    after = log.window(seg.cue_s, seg.end_s)
    up = raised.any(axis=1) & after
    if not up.any():
        below_m = RAISED_ABOVE_SHOULDER_M + log.robot_shoulder[after, :, 2] - log.robot_palm[after, :, 2]
        return _fail("no_response", f"no palm above its shoulder + 5 cm after the cue (nearest {below_m.min():.2f} m below)"
                     if below_m.size else "no frame after the cue")  # fmt: skip
    first = int(np.argmax(up))
    response = float(log.time_s[first] - seg.cue_s)
    if response > RESPONSE_DEADLINE_S:
        return _late(response, "arm raised")
    swing_m = 0.0
    for lateral in raised_palm_paths(log, first):
        if len(lateral) and _oscillates(lateral):
            return _ok(response)
        swing_m = max(swing_m, float(np.ptp(lateral)) if len(lateral) else 0.0)
    return _fail("incomplete", f"raised, but the raised palm swung {swing_m:.3f} m side to side in 3 s "
                               "(a wave: 0.05 m and 2 reversals)", response)  # fmt: skip


def handshake_gap(log: TrialLog) -> np.ndarray:
    """(T,) distance between the robot's right palm and the person's right palm, metres."""
    return np.linalg.norm(log.robot_palm[:, 1] - log.human_palm[:, 0], axis=1)


def score_handshake(seg: Segment, log: TrialLog) -> Outcome:
    if (wrong := _walking_in(seg, log)) is not None:
        return wrong
    dist = handshake_gap(log)
    after = log.window(seg.cue_s, seg.end_s)
    touch = (dist < HANDSHAKE_RADIUS_M) & after
    run = 0
    for i in np.flatnonzero(after):
        run = run + 1 if touch[i] else 0
        if run >= HANDSHAKE_HOLD_FRAMES:
            start = i - HANDSHAKE_HOLD_FRAMES + 1
            response = float(log.time_s[start] - seg.cue_s)
            return _late(response, "hands joined") if response > RESPONSE_DEADLINE_S else _ok(response)
    nearest = f"the right palm came within {dist[after].min():.3f} m of the person's" if after.any() else "no frame after the cue"
    if not np.any((dist < 0.15) & after):
        return _fail("no_response", nearest)
    first = int(np.argmax(touch)) if touch.any() else None
    held = f"; within 5 cm for {_longest_run(touch) * FRAME_S:.1f} s at most (needs {HANDSHAKE_HOLD_S:.0f} s)"
    return _fail("incomplete", nearest + held, None if first is None else float(log.time_s[first] - seg.cue_s))


def _reception(seg: Segment, log: TrialLog, hold_until_s: float) -> Outcome:
    """The hand-over part shared by payload_reception and walk_with_payload."""
    rel_x = np.stack([np.cos(log.base_pose[:, 2]) * (log.robot_palm[:, k, 0] - log.base_pose[:, 0])
                      + np.sin(log.base_pose[:, 2]) * (log.robot_palm[:, k, 1] - log.base_pose[:, 1])
                      for k in (0, 1)], axis=1)  # fmt: skip
    ready = np.all((rel_x > 0.2) & (log.robot_palm[:, :, 2] > 0.6), axis=1) & log.window(seg.cue_s, seg.end_s)
    response = float(log.time_s[int(np.argmax(ready))] - seg.cue_s) if ready.any() else None
    held = log.window(seg.release_s + 0.5, hold_until_s)
    after_release = log.window(seg.release_s, hold_until_s)
    dropped = (log.box_on_floor | (log.box_pos[:, 2] < BOX_MIN_HEIGHT_M)) & after_release & ~log.box_held
    release_after_s = seg.release_s - seg.cue_s
    in_time = response is not None and response <= release_after_s
    if dropped.any():
        detail = _drop_detail(seg, log, dropped)
        if not in_time:
            # The person hands over at a fixed time: arms raised too late drop it on the spot.
            ready_s = "never" if response is None else f"{response:.1f} s after the cue"
            detail = f"the arms were not ready at the release (ready {ready_s}); " + detail
        return _fail("dropped_payload", detail, response)
    if response is None:
        return _fail("no_response", "the arms were never ready: both palms 0.2 m ahead and 0.6 m high")
    if not in_time:
        return _fail("late", f"arms ready {response:.1f} s after the cue, the box released at "
                             f"{release_after_s:.1f} s", response)  # fmt: skip
    # Tolerate contact flicker of up to 3 frames (a box settling on two capsules).
    gaps = held & ~log.box_on_robot & ~log.box_held
    if _longest_run(gaps) > 3:
        return _fail("incomplete", f"the box off the arms for {_longest_run(gaps) * FRAME_S:.1f} s from "
                                   f"{_first_s(log, gaps):.1f} s", response)  # fmt: skip
    return _ok(response)


def _drop_detail(seg: Segment, log: TrialLog, dropped: np.ndarray) -> str:
    """When the box fell, against the hand-over and the walk-off, and what the robot did then."""
    i = int(np.argmax(dropped))
    fell = f"fell below {BOX_MIN_HEIGHT_M} m at {log.time_s[i]:.1f} s"
    carried = log.box_on_robot & log.window(seg.release_s, log.time_s[i] + FRAME_S)
    if not carried.any():
        return f"the box {fell}, {log.time_s[i] - seg.release_s:.1f} s after the release, never on the arms"
    last = int(np.flatnonzero(carried)[-1])
    t = float(log.time_s[last])
    when = f"{t - seg.release_s:.1f} s after the release"
    if seg.walk_start_s:
        when += f", {t - seg.walk_start_s:+.1f} s from the person walking off"
    palms = log.robot_palm[last, :, 2]
    return (f"the box left the arms at {t:.1f} s ({when}) and {fell}; then walking {log.walk_goal[last, 0]:.2f} "
            f"forward, {log.walk_goal[last, 2]:+.2f} turn, palms {palms[0]:.2f} / {palms[1]:.2f} m high")  # fmt: skip


def _longest_run(mask: np.ndarray) -> int:
    best = run = 0
    for v in mask:
        run = run + 1 if v else 0
        best = max(best, run)
    return best


def score_payload_reception(seg: Segment, log: TrialLog) -> Outcome:
    if (wrong := _walking_in(seg, log)) is not None:
        return wrong
    return _reception(seg, log, seg.takeback_s + 1.0)


def _follow(seg: Segment, log: TrialLog) -> Outcome:
    moving = (log.walk_goal[:, 0] > 0) & log.window(seg.walk_start_s, seg.end_s)
    if not moving.any():
        return _fail("no_response", f"never walked forward after the person set off at {seg.walk_start_s:.1f} s")
    response = float(log.time_s[int(np.argmax(moving))] - seg.walk_start_s)
    if response > RESPONSE_DEADLINE_S:
        return _late(response, "set off", "the person did")
    judged = log.window(seg.walk_start_s + RESPONSE_DEADLINE_S, seg.walk_end_s + 1.0)
    rel = log.human_xy - log.base_pose[:, :2]
    dist = np.linalg.norm(rel, axis=1)
    heading_err = np.abs((np.arctan2(rel[:, 1], rel[:, 0]) - log.base_pose[:, 2] + np.pi) % (2 * np.pi) - np.pi)
    bad = judged & ((dist < FOLLOW_RANGE_M[0]) | (dist > FOLLOW_RANGE_M[1]) | (heading_err > HEADING_ERROR_MAX_RAD))
    if bad.any():
        i = int(np.argmax(bad))
        return _fail("incomplete", f"at {log.time_s[i]:.1f} s the person was {dist[i]:.2f} m away "
                                   f"(keep {FOLLOW_RANGE_M[0]}-{FOLLOW_RANGE_M[1]} m) and {np.rad2deg(heading_err[i]):.0f} deg "
                                   f"off the heading (at most {np.rad2deg(HEADING_ERROR_MAX_RAD):.0f}); farthest "
                                   f"{dist[judged].max():.2f} m", response)  # fmt: skip
    return _ok(response)


def _early_walk(seg: Segment, log: TrialLog) -> Outcome | None:
    early = walking(log) & log.window(seg.start_s, seg.walk_start_s)
    if early.any():
        return _fail("false_trigger", _walked(log, early, f"before the person set off at {seg.walk_start_s:.1f} s"))
    return None


def score_walk(seg: Segment, log: TrialLog) -> Outcome:
    raised = arm_raised(log).any(axis=1) & log.window(seg.start_s, seg.end_s)
    if raised.any():
        return _fail("wrong_behaviour", _raised(log, raised, f"in the {seg.behaviour} scene"))
    return _early_walk(seg, log) or _follow(seg, log)


def score_walk_with_payload(seg: Segment, log: TrialLog) -> Outcome:
    if (early := _early_walk(seg, log)) is not None:
        return early
    handover = _reception(seg, log, seg.takeback_s + 1.0 if seg.takeback_s else seg.end_s)
    if not handover.success:
        return handover
    return _follow(seg, log)


def score_quiet(seg: Segment, log: TrialLog) -> Outcome:
    """idle / passerby: nothing should happen."""
    inside = log.window(seg.start_s, seg.end_s)
    raised, walked = arm_raised(log).any(axis=1) & inside, walking(log) & inside
    where = f"in the {seg.behaviour} scene"
    if raised.any():
        return _fail("false_trigger", _raised(log, raised, where))
    if walked.any():
        return _fail("false_trigger", _walked(log, walked, where))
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
    """Score every segment; a scene succeeds when all its segments do. A failure in a scene
    with a background passer-by says when it crossed: false triggers gather in such scenes."""
    results = tuple(SCORERS[seg.behaviour](seg, log) for seg in scene.segments)
    if len(results) == 1:
        outcome = results[0]
    else:
        failed = [r for r in results if not r.success]
        first = failed[0] if failed else results[0]
        outcome = Outcome(success=not failed, reason=first.reason, response_time_s=first.response_time_s,
                          segments=results, detail=first.detail)  # fmt: skip
    return _with_passerby(scene, outcome)


def _with_passerby(scene: Scene, outcome: Outcome) -> Outcome:
    p = scene.passerby
    if outcome.success or p is None:
        return outcome
    return dataclasses.replace(outcome, detail=f"{outcome.detail}; a passer-by walked across {p.x_m:.1f} m ahead from "
                                               f"{p.start_s:.1f} s")  # fmt: skip
