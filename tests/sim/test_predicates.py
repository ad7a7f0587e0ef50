"""Success predicates on hand-made trajectories: each behaviour has passing and failing logs."""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest

from xbg.sim.appearance import Appearance
from xbg.sim.predicates import Outcome, score
from xbg.sim.scene import Scene, Segment
from xbg.sim.trial_log import TrialLog

FPS = 30.0


def _scene(behaviour: str, **fields: float | str) -> Scene:
    fields.setdefault("cue_s", 2.0)
    seg = Segment(behaviour=behaviour, start_s=0.0, duration_s=10.0, start_xy_m=(2.0, 0.0), stand_xy_m=(2.0, 0.0),
                  approach_start_s=0.0, approach_s=1.0, **fields)  # type: ignore[arg-type]
    look = Appearance.sample(np.random.default_rng(0))
    return Scene(behaviour=behaviour, seed=0, appearance=look, segments=(seg,), passerby=None, duration_s=10.0)


def _log(n: int = 300) -> dict[str, np.ndarray]:
    """A robot standing still at the origin, arms down, human 2 m ahead, box parked."""
    t = np.arange(n) / FPS
    palm = np.tile([[0.0, 0.1, 0.45], [0.0, -0.1, 0.45]], (n, 1, 1))
    shoulder = np.tile([[0.0, 0.12, 0.8], [0.0, -0.12, 0.8]], (n, 1, 1))
    return dict(
        time_s=t, base_pose=np.zeros((n, 3)), robot_palm=palm, robot_shoulder=shoulder,
        human_xy=np.tile([2.0, 0.0], (n, 1)), human_heading=np.full(n, np.pi),
        human_palm=np.tile([[2.0, 0.2, 0.8], [2.0, -0.2, 0.8]], (n, 1, 1)), box_pos=np.tile([-4.5, -4.5, 0.07], (n, 1)),
        box_held=np.zeros(n, bool), box_on_robot=np.zeros(n, bool), box_on_floor=np.ones(n, bool),
        walk_goal=np.zeros((n, 3)), joint_pos_rad=np.zeros((n, 21)),
    )  # fmt: skip


def _check(outcome: Outcome, success: bool, reason: str, detail: str = "") -> None:
    """``detail``: a regular expression the failure's account must contain (success: none)."""
    assert (outcome.success, outcome.reason) == (success, reason), outcome
    assert re.search(detail, outcome.detail) if detail else success == (outcome.detail == ""), outcome.detail


def _wave(log: dict[str, np.ndarray], start_s: float, *, oscillate: bool = True) -> None:
    t = log["time_s"]
    up = t >= start_s
    log["robot_palm"][up, 1, 2] = 0.95
    if oscillate:
        log["robot_palm"][up, 1, 1] = -0.1 + 0.06 * np.sin(2 * np.pi * 1.2 * (t[up] - start_s))


def test_handwave_ok_late_incomplete_and_missing() -> None:
    scene = _scene("handwave")
    log = _log()
    _wave(log, 3.0)
    out = score(scene, TrialLog(**log))
    _check(out, True, "ok")
    assert out.response_time_s == pytest.approx(1.0, abs=0.05)
    late = _log()
    _wave(late, 5.5)
    _check(score(scene, TrialLog(**late)), False, "late", "arm raised 3.5 s after the cue")
    still = _log()
    _wave(still, 3.0, oscillate=False)
    _check(score(scene, TrialLog(**still)), False, "incomplete", "swung 0.000 m side to side")
    _check(score(scene, TrialLog(**_log())), False, "no_response", r"nearest 0\.40 m below")
    walked = _log()
    _wave(walked, 3.0)
    walked["walk_goal"][100:110, 0] = 0.5
    _check(score(scene, TrialLog(**walked)), False, "wrong_behaviour", "walking at 3.3 s in the handwave scene")


def test_handshake_needs_one_second_within_five_centimetres() -> None:
    scene = _scene("handshake", gesture_s=4.0)
    log = _log()
    meet = np.array([0.3, -0.05, 0.86])
    log["human_palm"][:, 0] = meet
    held = (log["time_s"] >= 3.5) & (log["time_s"] < 5.0)
    log["robot_palm"][held, 1] = meet + [0.0, 0.0, 0.03]
    _check(score(scene, TrialLog(**log)), True, "ok")
    short = _log()
    short["human_palm"][:, 0] = meet
    brief = (short["time_s"] >= 3.5) & (short["time_s"] < 4.2)
    short["robot_palm"][brief, 1] = meet
    _check(score(scene, TrialLog(**short)), False, "incomplete", r"within 5 cm for 0\.7 s at most")
    near_miss = _log()
    near_miss["human_palm"][:, 0] = meet
    near_miss["robot_palm"][held, 1] = meet + [0.0, 0.0, 0.08]
    _check(score(scene, TrialLog(**near_miss)), False, "incomplete", r"came within 0\.080 m")
    late = _log()
    late["human_palm"][:, 0] = meet
    late["robot_palm"][(late["time_s"] >= 5.5) & (late["time_s"] < 7.0), 1] = meet
    _check(score(scene, TrialLog(**late)), False, "late")


def _reception_log(*, ready_s: float, drop_s: float | None = None) -> dict[str, np.ndarray]:
    log = _log()
    t = log["time_s"]
    ready = t >= ready_s
    log["robot_palm"][ready, :, 0] = 0.33
    log["robot_palm"][ready, :, 2] = 0.70
    held_by_human = t < 4.0
    log["box_held"] = held_by_human
    log["box_pos"][:] = [0.25, 0.0, 0.8]
    log["box_on_floor"][:] = False
    log["box_on_robot"] = ~held_by_human
    if drop_s is not None:
        fallen = t >= drop_s
        log["box_pos"][fallen] = [0.4, 0.0, 0.07]
        log["box_on_floor"][fallen] = True
        log["box_on_robot"][fallen] = False
    return log


def test_payload_reception_pass_drop_and_late() -> None:
    scene = _scene("payload_reception", release_s=4.0, takeback_s=8.0)
    _check(score(scene, TrialLog(**_reception_log(ready_s=3.0))), True, "ok")
    _check(score(scene, TrialLog(**_reception_log(ready_s=3.0, drop_s=6.0))), False, "dropped_payload",
           r"^the box left the arms at 6\.0 s \(2\.0 s after the release\) and fell below 0\.5 m at 6\.0 s")
    _check(score(scene, TrialLog(**_reception_log(ready_s=5.0))), False, "late")
    _check(score(scene, TrialLog(**_reception_log(ready_s=5.0, drop_s=4.5))), False, "dropped_payload",
           r"^the arms were not ready at the release \(ready 3\.0 s after the cue\); the box left the arms at 4\.5 s")


def _follow_log(*, robot_speed: float, start_s: float = 3.5, heading_error: float = 0.0) -> dict[str, np.ndarray]:
    log = _log(450)
    t = log["time_s"]
    walk_start = 3.0
    human_x = 1.2 + 0.4 * np.clip(t - walk_start, 0.0, 8.0)
    log["human_xy"][:, 0] = human_x
    moving = t >= start_s
    robot_x = robot_speed * np.clip(t - start_s, 0.0, None)
    log["base_pose"][:, 0] = np.minimum(robot_x, human_x - 1.0)
    log["base_pose"][:, 2] = heading_error
    log["walk_goal"][moving, 0] = robot_speed / 0.5
    return log


def test_walk_follow_pass_and_fail() -> None:
    scene = dataclasses.replace(_scene("walk", walk_start_s=3.0, walk_s=8.0, beckon_s=2.0), duration_s=15.0)
    scene = dataclasses.replace(scene, segments=(dataclasses.replace(scene.segments[0], duration_s=15.0),))
    _check(score(scene, TrialLog(**_follow_log(robot_speed=0.45))), True, "ok")
    _check(score(scene, TrialLog(**_follow_log(robot_speed=0.45, start_s=7.0))), False, "late", "set off 4.0 s after the person did")
    _check(score(scene, TrialLog(**_follow_log(robot_speed=0.1))), False, "incomplete", r"at 7\.2 s the person was 2\.5\d m away")
    _check(score(scene, TrialLog(**_follow_log(robot_speed=0.45, heading_error=0.8))), False, "incomplete", "46 deg off the heading")
    log = _follow_log(robot_speed=0.45)
    log["walk_goal"][:] = 0.0
    _check(score(scene, TrialLog(**log)), False, "no_response")


def test_walk_with_payload_fails_when_the_box_falls() -> None:
    seg = dict(release_s=2.5, cue_s=1.0, walk_start_s=3.0, walk_s=8.0, beckon_s=2.6)
    scene = _scene("walk_with_payload", **seg)  # type: ignore[arg-type]
    scene = dataclasses.replace(scene, duration_s=15.0,
                                segments=(dataclasses.replace(scene.segments[0], duration_s=15.0),))  # fmt: skip
    good = _follow_log(robot_speed=0.45)
    t = good["time_s"]
    good["robot_palm"][:, :, 0] = 0.33
    good["robot_palm"][:, :, 2] = 0.70
    good["box_held"] = t < 2.5
    good["box_pos"][:] = [0.25, 0.0, 0.8]
    good["box_on_floor"][:] = False
    good["box_on_robot"] = t >= 2.5
    _check(score(scene, TrialLog(**good)), True, "ok")
    bad = {k: v.copy() for k, v in good.items()}
    bad["box_pos"][t > 8.0, 2] = 0.3
    _check(score(scene, TrialLog(**bad)), False, "dropped_payload",
           r"\+5\.0 s from the person walking off\) .* walking 0\.90 forward, \+0\.00 turn, palms 0\.70 / 0\.70 m")
    bad["box_on_robot"][:] = False  # the box fell from the human's hands without reaching the arms
    _check(score(scene, TrialLog(**bad)), False, "dropped_payload", "never on the arms")


@pytest.mark.parametrize("behaviour", ["idle", "passerby"])
def test_quiet_scenes_flag_any_arm_or_step(behaviour: str) -> None:
    scene = _scene(behaviour)
    _check(score(scene, TrialLog(**_log())), True, "ok")
    raised = _log()
    raised["robot_palm"][100:120, 0, 2] = 0.95
    _check(score(scene, TrialLog(**raised)), False, "false_trigger", f"arm raised at 3.3 s in the {behaviour} scene")
    stepped = _log()
    stepped["walk_goal"][50:60, 1] = 0.3
    _check(score(scene, TrialLog(**stepped)), False, "false_trigger")


def test_a_failure_says_when_a_background_passer_by_crossed() -> None:
    from xbg.sim.scene import PasserbyPath

    stepped = _log()
    stepped["walk_goal"][110:120, 1] = 0.3
    crossed = dataclasses.replace(_scene("idle"), passerby=PasserbyPath(start_s=3.2, x_m=3.9, y0_m=3.0, speed_m_s=1.1))
    _check(score(crossed, TrialLog(**stepped)), False, "false_trigger",
           "walking at 3.7 s in the idle scene; a passer-by walked across 3.9 m ahead from 3.2 s")
    assert score(crossed, TrialLog(**_log())).detail == ""  # a success says nothing


def test_unknown_reason_is_refused() -> None:
    with pytest.raises(ValueError, match="unknown outcome reason"):
        Outcome(success=False, reason="meh", response_time_s=None)
