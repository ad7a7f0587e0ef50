"""The room is placed around the robot at each segment of a chained scene, never in a single one."""

from __future__ import annotations

import mujoco
import numpy as np

from xbg.sim.env import SimEnv
from xbg.sim.expert import Expert
from xbg.sim.human import robot_to_world, yaw_quat
from xbg.sim.predicates import score
from xbg.sim.scene import Scene
from xbg.sim.world import ROOM_HALF_M


def _in_frame(pose: np.ndarray, world_xy: np.ndarray) -> np.ndarray:
    """World floor points (..., 2) in the frame of base pose ``pose`` (x, y, yaw)."""
    x, y, yaw = pose
    c, s = np.cos(yaw), np.sin(yaw)
    dx, dy = world_xy[..., 0] - x, world_xy[..., 1] - y
    return np.stack([c * dx + s * dy, -s * dx + c * dy], axis=-1)


def test_robot_to_world_is_the_inverse_of_the_robot_frame() -> None:
    pose = np.array([3.0, -2.0, 0.7])
    points = np.array([[6.0, 0.0, 2.5], [-1.5, 2.5, 0.4]])
    world = robot_to_world(pose, points)
    np.testing.assert_allclose(_in_frame(pose, world[:, :2]), points[:, :2], atol=1e-12)
    np.testing.assert_array_equal(world[:, 2], points[:, 2])
    np.testing.assert_array_equal(robot_to_world(np.zeros(3), points), points)  # exactly: single scenes are unchanged
    np.testing.assert_array_equal(robot_to_world(pose, points[0]), world[0])  # one point as (3,)
    q = yaw_quat(0.7)
    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, q)
    np.testing.assert_allclose(mat.reshape(3, 3)[:2, 0], [np.cos(0.7), np.sin(0.7)], atol=1e-12)


def test_a_single_walk_never_moves_its_room() -> None:
    scene = Scene.sample("walk", 3)
    env = SimEnv(render=False, image_size=32)
    env.reset(scene)
    expert = Expert(scene)
    clutter = env.clutter_m.copy()
    for _ in range(scene.n_frames - 1):
        env.step(*expert.act(env))
    assert np.hypot(*env.robot_pose[:2]) > 1.0  # the robot walked
    np.testing.assert_array_equal(env.room_pose, np.zeros(3))
    np.testing.assert_array_equal(env.data.mocap_pos[env.room_mocap], np.zeros(3))
    np.testing.assert_array_equal(env.clutter_m, clutter)


def test_a_chain_of_walks_keeps_the_robot_in_the_room_and_the_room_as_at_a_start() -> None:
    scene = Scene.chain(["walk", "walk", "walk", "handshake"], 5, "train")
    env = SimEnv(render=False, image_size=32)
    env.reset(scene)
    expert = Expert(scene)
    m = env.model
    wall = m.geom("wall0").id  # the wall straight ahead at a scene's start
    segment = scene.segments[0]
    farthest_from_origin = farthest_from_room = 0.0
    clutter_at_start = _in_frame(env.robot_pose, env.clutter_m[:, :2])
    checked = 0
    for _ in range(scene.n_frames - 1):
        env.step(*expert.act(env))
        farthest_from_origin = max(farthest_from_origin, float(np.hypot(*env.robot_pose[:2])))
        farthest_from_room = max(farthest_from_room, float(np.hypot(*(env.robot_pose[:2] - env.room_pose[:2]))))
        if scene.segment_at(env.time_s) is not segment:  # the first frame of the next segment
            segment = scene.segment_at(env.time_s)
            np.testing.assert_allclose(env.room_pose, env.robot_pose, atol=0.02)  # one frame of walking at most
            np.testing.assert_allclose(_in_frame(env.robot_pose, env.data.geom_xpos[wall, :2]), [ROOM_HALF_M, 0.0], atol=0.1)
            np.testing.assert_allclose(_in_frame(env.robot_pose, env.clutter_m[:, :2]), clutter_at_start, atol=0.1)
            checked += 1
    assert checked == 3
    # Without the placement these three walks take the robot out through the wall at 6 m.
    assert farthest_from_origin > ROOM_HALF_M
    assert farthest_from_room < ROOM_HALF_M - 1.0
    assert score(scene, env.trial_log()).success
