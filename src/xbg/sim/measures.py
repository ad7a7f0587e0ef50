"""Continuous per-trial measures: how well a behaviour was carried out, not only whether.

Pass/fail needs many networks to show a small effect; these move before the predicates flip
(the standards' "prefer continuous per-trial measures when screening"). Each is read from the
same ``TrialLog`` the predicates score, for the scene's first segment of its kind:

- ``palm_swing_m`` (hand wave): the larger side-to-side swing (peak to peak, m) of a raised
  palm in the 3 s after it was first raised (the predicate asks 0.05 m and 2 reversals); 0
  when no palm was raised.
- ``palm_reversals`` (hand wave): the most changes of direction of a raised palm in those 3 s
  (the predicate asks 2; a wide but slow wave shows 1 here).
- ``farthest_follow_m`` (walks): the farthest the person got from the robot while walking
  (the predicate allows 2.5 m).
- ``handshake_gap_m`` (handshake): the smallest gap between the robot's right palm and the
  person's that the robot kept for the predicate's hold (1 s) after the cue: the largest gap
  in the best such second (the predicate asks under 0.05 m).
- ``walked_m`` (idle, passer-by): how far the base moved (path length, m): a false trigger's
  size (the predicate fails any non-zero walking goal, however short the walk).
- ``carry_shoulder_pitch_deg`` (payload scenes): the higher of the two shoulder pitches,
  averaged from 1 s after the release to the take-back or the end (the reception pose holds
  -50 deg; an arm that sank shows here first).
"""

from __future__ import annotations

import numpy as np

from xbg.sim.predicates import HANDSHAKE_HOLD_FRAMES, arm_raised, handshake_gap, raised_palm_paths, reversals
from xbg.sim.scene import Scene
from xbg.sim.trial_log import TrialLog
from xbg.spec.robot import ICUB_SIM

SHOULDER_PITCH = (ICUB_SIM.joint_names.index("l_shoulder_pitch"), ICUB_SIM.joint_names.index("r_shoulder_pitch"))


def _first_raise_paths(log: TrialLog, from_s: float, to_s: float) -> list[np.ndarray]:
    """Per side, the raised palm's lateral path in the 3 s after the first raise in
    ``[from_s, to_s)`` (``raised_palm_paths``); no path when no palm was raised there."""
    up = arm_raised(log).any(axis=1) & log.window(from_s, to_s)
    return raised_palm_paths(log, int(np.argmax(up))) if up.any() else []


def palm_swing_m(log: TrialLog, *, from_s: float, to_s: float) -> float:
    """Peak-to-peak lateral swing (m) of the more swinging raised palm within 3 s of its first
    raise in ``[from_s, to_s)``; 0.0 when no palm was raised there."""
    return max((float(np.ptp(lateral)) for lateral in _first_raise_paths(log, from_s, to_s) if len(lateral)),
               default=0.0)  # fmt: skip


def palm_reversals(log: TrialLog, *, from_s: float, to_s: float) -> int:
    """The most changes of direction of a raised palm within 3 s of its first raise in
    ``[from_s, to_s)`` (as the predicate counts them); 0 when no palm was raised there."""
    return max((reversals(lateral) for lateral in _first_raise_paths(log, from_s, to_s) if len(lateral) > 1),
               default=0)  # fmt: skip


def farthest_follow_m(scene: Scene, log: TrialLog) -> float | None:
    """The farthest the person got from the robot while walking (m); None without a walk."""
    walking = np.zeros(len(log.time_s), dtype=bool)
    for seg in scene.segments:
        if seg.walk_s > 0:
            walking |= log.window(seg.walk_start_s, seg.walk_end_s)
    if not walking.any():
        return None
    return float(np.linalg.norm(log.human_xy - log.base_pose[:, :2], axis=1)[walking].max())


def handshake_gap_m(log: TrialLog, *, from_s: float, to_s: float) -> float | None:
    """The smallest right-palm gap (m) held for the handshake predicate's hold
    (``HANDSHAKE_HOLD_FRAMES``) within ``[from_s, to_s)``: the minimum over every such span of
    its largest gap; None when the span is shorter."""
    gap = handshake_gap(log)[log.window(from_s, to_s)]
    if len(gap) < HANDSHAKE_HOLD_FRAMES:
        return None
    return float(np.lib.stride_tricks.sliding_window_view(gap, HANDSHAKE_HOLD_FRAMES).max(axis=1).min())


def walked_m(log: TrialLog, *, from_s: float, to_s: float) -> float:
    """The base's path length (m) within ``[from_s, to_s)``."""
    xy = log.base_pose[log.window(from_s, to_s), :2]
    return float(np.linalg.norm(np.diff(xy, axis=0), axis=1).sum())


def trial_measures(scene: Scene, log: TrialLog) -> dict[str, float]:
    """The measures that apply to ``scene`` (see the module docstring), rounded to 0.1 mm / 0.01 deg."""
    out: dict[str, float] = {}
    for seg in scene.segments:
        if seg.behaviour == "handwave" and "palm_swing_m" not in out:
            out["palm_swing_m"] = round(palm_swing_m(log, from_s=seg.cue_s, to_s=seg.end_s), 4)
            out["palm_reversals"] = float(palm_reversals(log, from_s=seg.cue_s, to_s=seg.end_s))
        if seg.behaviour == "handshake" and "handshake_gap_m" not in out:
            if (gap := handshake_gap_m(log, from_s=seg.cue_s, to_s=seg.end_s)) is not None:
                out["handshake_gap_m"] = round(gap, 4)
        if seg.behaviour in ("idle", "passerby") and "walked_m" not in out:
            out["walked_m"] = round(walked_m(log, from_s=seg.start_s, to_s=seg.end_s), 4)
        if seg.uses_payload and seg.release_s > 0 and "carry_shoulder_pitch_deg" not in out:
            carried = log.window(seg.release_s + 1.0, seg.takeback_s if seg.takeback_s > 0 else seg.end_s)
            if carried.any():
                pitch = log.joint_pos_rad[carried][:, SHOULDER_PITCH].mean(axis=0)
                out["carry_shoulder_pitch_deg"] = round(float(np.rad2deg(pitch.max())), 2)
    if (far := farthest_follow_m(scene, log)) is not None:
        out["farthest_follow_m"] = round(far, 4)
    return out


__all__ = ["farthest_follow_m", "handshake_gap_m", "palm_reversals", "palm_swing_m", "trial_measures", "walked_m"]
