"""SimEnv: reset and 30 ticks of every behaviour, shapes, dtypes, units, limits, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from xbg.sim.env import SimEnv, SimObservation, rest_pose_rad
from xbg.sim.robot_model import urdf_limits_rad
from xbg.sim.scene import Scene
from xbg.spec.behaviours import BEHAVIOURS, behaviour_id
from xbg.spec.errors import DataError
from xbg.spec.robot import ICUB_SIM


def _check_obs(obs: SimObservation, size: int) -> None:
    assert obs.rgb.shape == (size, size, 3) and obs.rgb.dtype == np.uint8
    assert obs.depth_mm.shape == (size, size) and obs.depth_mm.dtype == np.uint16
    assert obs.joint_pos_rad.shape == (21,) and obs.motor_current.shape == (8,) and obs.walk_goal.shape == (3,)
    for v in (obs.joint_pos_rad, obs.motor_current, obs.walk_goal):
        assert np.isfinite(v).all()
    # Joint positions are radians: within the spec's limits plus servo overshoot.
    lo, hi = ICUB_SIM.limits_rad()
    assert np.all(obs.joint_pos_rad >= lo - 0.05) and np.all(obs.joint_pos_rad <= hi + 0.05)
    assert np.abs(obs.motor_current).max() < 5.0  # amperes, arm motors


@pytest.mark.parametrize("behaviour", BEHAVIOURS)
def test_every_behaviour_resets_and_steps(behaviour: str) -> None:
    env = SimEnv(render=False, image_size=32)
    scene = Scene.sample(behaviour, 1)
    obs = env.reset(scene)
    _check_obs(obs, 32)
    assert obs.time_s == 0.0 and obs.behaviour == behaviour and obs.behaviour_id == behaviour_id(behaviour)
    q = rest_pose_rad()
    for k in range(30):
        obs = env.step(q, np.zeros(3))
        _check_obs(obs, 32)
    assert obs.time_s == pytest.approx(1.0)
    log = env.trial_log()
    assert len(log) == 31 and np.isfinite(log.human_palm).all() and np.isfinite(log.box_pos).all()
    qpos, qvel = env.sim_state()
    assert np.isfinite(qpos).all() and np.isfinite(qvel).all()


def test_references_are_clamped_to_both_limit_sets_and_reached() -> None:
    env = SimEnv(render=False)
    env.reset(Scene.sample("idle", 0))
    lo_u, hi_u = urdf_limits_rad(env.model)
    lo_s, hi_s = ICUB_SIM.limits_rad()
    assert np.all(env.lo_rad >= lo_u) and np.all(env.lo_rad >= lo_s)
    assert np.all(env.hi_rad <= hi_u) and np.all(env.hi_rad <= hi_s)
    target = rest_pose_rad()
    target[ICUB_SIM.joint_names.index("r_elbow")] = 5.0  # far beyond the limit
    for _ in range(45):
        obs = env.step(target, np.zeros(3))
    elbow = ICUB_SIM.joint_names.index("r_elbow")
    # The servo stops at the clipped limit, never beyond it.
    assert env.hi_rad[elbow] - 0.01 < obs.joint_pos_rad[elbow] <= env.hi_rad[elbow] + 0.01


def test_a_held_pose_is_tracked_without_gravity_sag() -> None:
    """Gravity is fed forward, so a policy's reference is where the arm ends up (no droop to
    compound when measured positions are replayed as references)."""
    env = SimEnv(render=False)
    env.reset(Scene.sample("idle", 0))
    pose = rest_pose_rad()
    for joint, deg in (("r_shoulder_pitch", -80), ("r_elbow", 60), ("l_shoulder_pitch", -45)):
        pose[ICUB_SIM.joint_names.index(joint)] = np.deg2rad(deg)
    for _ in range(60):
        obs = env.step(pose, np.zeros(3))
    assert np.abs(obs.joint_pos_rad - env.q_ref).max() < 0.005


def test_holding_an_arm_up_draws_more_current_than_resting() -> None:
    env = SimEnv(render=False)
    env.reset(Scene.sample("idle", 0))
    rest = rest_pose_rad()
    for _ in range(45):
        obs_rest = env.step(rest, np.zeros(3))
    up = rest.copy()
    up[ICUB_SIM.joint_names.index("r_shoulder_pitch")] = np.deg2rad(-85)
    for _ in range(60):
        obs_up = env.step(up, np.zeros(3))
    k = ICUB_SIM.current_joints.index("r_shoulder_pitch")
    assert abs(obs_up.motor_current[k]) > abs(obs_rest.motor_current[k]) + 0.1


def test_bad_commands_are_refused() -> None:
    env = SimEnv(render=False)
    env.reset(Scene.sample("idle", 0))
    with pytest.raises(DataError, match="expected joint_ref_rad"):
        env.step(np.zeros(20), np.zeros(3))
    with pytest.raises(DataError, match="non-finite"):
        env.step(np.full(21, np.nan), np.zeros(3))
    with pytest.raises(RuntimeError, match="before reset"):
        SimEnv(render=False).step(np.zeros(21), np.zeros(3))


@pytest.mark.gl
def test_rendered_frames_show_the_person_at_the_right_depth(gl_context: None) -> None:
    env = SimEnv(image_size=48)
    scene = Scene.sample("handwave", 2)
    obs = env.reset(scene)
    _check_obs(obs, 48)
    for _ in range(10):
        obs = env.step(rest_pose_rad(), np.zeros(3))
    assert obs.rgb.std() > 5.0  # not a blank frame
    valid = obs.depth_mm[obs.depth_mm > 0]
    assert valid.size > 0.9 * obs.depth_mm.size  # every pixel hits the room
    person_mm = 1000.0 * np.hypot(*(env.human.xy - env.robot_pose[:2]))
    assert valid.min() < person_mm + 300.0  # something (the person) as near as the person is
    env.close()


def test_icub_spec_limits_equal_the_loaded_urdf() -> None:
    # camera_tilt is the eye-tilt hinge the simulator adds, so its range comes from the spec.
    env = SimEnv(render=False)
    env.reset(Scene.sample("idle", 0))
    lo_u, hi_u = urdf_limits_rad(env.model)
    lo_s, hi_s = ICUB_SIM.limits_rad()
    np.testing.assert_allclose(lo_s, lo_u, atol=np.deg2rad(0.05))
    np.testing.assert_allclose(hi_s, hi_u, atol=np.deg2rad(0.05))
