"""The scripted human really performs its gestures (the policy has to see them)."""

from __future__ import annotations

import numpy as np

from xbg.sim.env import SimEnv, rest_pose_rad
from xbg.sim.human import CALL_WALKING_S, SHAKE_POINT_ROBOT_M
from xbg.sim.scene import Scene


def _run(behaviour: str, seed: int, until_s: float) -> tuple[SimEnv, Scene]:
    scene = Scene.sample(behaviour, seed)
    env = SimEnv(scene, render=False)
    env.reset()
    for _ in range(int(until_s * 30)):
        env.step(rest_pose_rad(), np.zeros(3))
    return env, scene


def test_waving_hand_rises_above_the_head_and_oscillates() -> None:
    for seed in (0, 1, 2):
        scene = Scene.sample("handwave", seed)
        seg = scene.segments[0]
        env, _ = _run("handwave", seed, seg.cue_s + seg.gesture_s)
        log = env.trial_log()
        during = log.window(seg.cue_s + 1.0, seg.cue_s + seg.gesture_s)
        top = log.human_palm[during, :, 2].max(axis=1)
        assert np.all(top > 1.4 * scene.appearance.human_scale), (seed, top.min())
        side = 0 if seg.hand in ("right", "both") else 1
        lateral = log.human_palm[during, side, 1]
        assert np.ptp(lateral) > 0.1  # side to side


def test_handshake_hand_reaches_the_meeting_point() -> None:
    scene = Scene.sample("handshake", 3)
    seg = scene.segments[0]
    env, _ = _run("handshake", 3, seg.cue_s + 2.0)
    palm = env.trial_log().human_palm[-1, 0]
    assert np.linalg.norm(palm - np.asarray(SHAKE_POINT_ROBOT_M)) < 0.05


def test_person_walks_away_from_the_robot() -> None:
    scene = Scene.sample("walk", 4)
    seg = scene.segments[0]
    env, _ = _run("walk", 4, seg.walk_end_s)
    log = env.trial_log()
    start = np.linalg.norm(log.human_xy[log.window(seg.walk_start_s, seg.walk_start_s + 0.1)][0])
    assert np.linalg.norm(log.human_xy[-1]) > start + 0.8 * seg.walk_speed_m_s * seg.walk_s


def _palms_out_m(log, frames: np.ndarray) -> np.ndarray:
    """(F, 2) each palm's distance sideways from the person's midline [m], at ``frames``."""
    left = np.stack([-np.sin(log.human_heading), np.cos(log.human_heading)], axis=1)[frames]
    rel = log.human_palm[frames, :, :2] - log.human_xy[frames, None, :]
    return np.abs(np.einsum("fkd,fd->fk", rel, left))


def test_the_walk_cue_calls_with_both_arms_out_beside_the_body_while_walking_away() -> None:
    # The paper's cue: the person walks away "moving both arms towards his body like calling
    # the robot". Out beside the body, the arms show from behind; a person who only steps
    # away has them down by the hips (0.2 m from the midline at scale 1).
    for behaviour, seed in (("walk", 3), ("walk_with_payload", 1)):
        scene = Scene.sample(behaviour, seed)
        seg = scene.segments[0]
        env, _ = _run(behaviour, seed, seg.walk_start_s + CALL_WALKING_S + 1.5)
        log = env.trial_log()
        s = scene.appearance.human_scale
        calling = _palms_out_m(log, log.window(seg.walk_start_s + 0.5, seg.walk_start_s + CALL_WALKING_S))
        assert calling.min() > 0.4 * s, (behaviour, calling.min())
        facing = log.window(seg.beckon_s + 0.5, seg.walk_start_s)
        forward = np.stack([np.cos(log.human_heading), np.sin(log.human_heading)], axis=1)[facing]
        pump = np.einsum("fd,fd->f", log.human_palm[facing, 0, :2] - log.human_xy[facing], forward)
        assert np.ptp(pump) > 0.1 * s  # towards the body and out again, facing the robot
        after = _palms_out_m(log, log.window(seg.walk_start_s + CALL_WALKING_S + 1.0, np.inf))
        assert after.max() < 0.3 * s, (behaviour, after.max())


def test_a_person_stepping_back_between_chained_interactions_keeps_facing_the_robot() -> None:
    scene = Scene.chain(["handshake", "handwave", "handshake"], 2, "train")
    env = SimEnv(scene, render=False)
    env.reset()
    for _ in range(scene.n_frames - 1):
        env.step(rest_pose_rad(), np.zeros(3))
    log = env.trial_log()
    robot_xy = log.base_pose[0, :2]
    distance = np.linalg.norm(log.human_xy - robot_xy, axis=1)
    to_robot = np.arctan2(robot_xy[1] - log.human_xy[:, 1], robot_xy[0] - log.human_xy[:, 0])
    off_facing = np.abs(np.angle(np.exp(1j * (log.human_heading - to_robot))))
    for seg in scene.segments[1:]:
        moving = log.window(seg.approach_start_s, seg.approach_start_s + seg.approach_s)
        assert np.ptp(distance[moving]) > 0.5  # it steps back (to wave), then forward (to shake hands)
        assert off_facing[moving].max() < np.deg2rad(10.0), np.rad2deg(off_facing[moving].max())


def test_a_person_coming_in_from_afar_walks_facing_where_it_goes() -> None:
    scene = Scene.sample("handshake", 4)
    seg = scene.segments[0]
    env, _ = _run("handshake", 4, seg.approach_start_s + 0.5 * seg.approach_s)
    log = env.trial_log()
    travel = np.asarray(seg.stand_xy_m) - np.asarray(seg.start_xy_m)
    go = np.arctan2(travel[1], travel[0])
    assert abs(np.angle(np.exp(1j * (log.human_heading[-1] - go)))) < np.deg2rad(10.0)
