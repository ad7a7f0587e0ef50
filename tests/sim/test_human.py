"""The scripted human really performs its gestures (the policy has to see them)."""

from __future__ import annotations

import numpy as np

from xbg.sim.env import SimEnv, rest_pose_rad
from xbg.sim.human import SHAKE_POINT_ROBOT_M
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
