"""The walking goal: the joypad's dead-zone, scaling, and the displacement it integrates to in the world."""

from __future__ import annotations

import numpy as np
import pytest

from xbg.sim.env import SimEnv, rest_pose_rad
from xbg.sim.scene import Scene
from xbg.sim.walking import WalkingConfig, WalkingCoordinator, joypad_goal


def test_the_joypad_sends_nothing_within_its_dead_zone_and_rescales_beyond_it() -> None:
    out = joypad_goal(np.array([0.049, -0.525, 3.0]))
    assert out == pytest.approx([0.0, -0.5, 1.0])
    # Continuous at the dead-zone's edge: no jump the robot would feel.
    assert joypad_goal(np.array([0.0501, -0.0501, 0.06]), deadzone=0.05) == pytest.approx(np.array([1e-4, -1e-4, 0.01]) / 0.95)


def test_the_controller_acts_on_small_goals_and_clips_large_or_non_finite_ones() -> None:
    # The walking controller has no dead-band: the runtime's 0.2 is applied to the network's
    # outputs before they are sent (runtime.gate), a joypad's 0.05 by the joypad.
    walker = WalkingCoordinator()
    assert walker.set_goal(np.array([0.1, 3.0, np.nan])).tolist() == [0.1, 1.0, 0.0]
    for _ in range(5000):
        v = walker.advance(1e-3)
    assert v == pytest.approx([0.05, 1.0, 0.0], abs=1e-4)


def test_velocity_is_scaled_and_smoothed() -> None:
    walker = WalkingCoordinator()
    walker.set_goal(np.array([1.0, -0.5, 0.4]))
    for _ in range(3000):
        v = walker.advance(1e-3)
    assert v == pytest.approx([0.5, -0.5, 0.2], abs=1e-4)


def _expected_distance(speed: float, t_s: float, tau_s: float) -> float:
    """Displacement of a first-order velocity lag from rest: v (t - tau (1 - e^(-t/tau)))."""
    return speed * (t_s - tau_s * (1.0 - np.exp(-t_s / tau_s)))


def test_walking_goal_integrates_to_the_expected_displacement() -> None:
    env = SimEnv(render=False)
    env.reset(Scene.sample("idle", 0))
    q = rest_pose_rad()
    n = 90  # 3 s
    for _ in range(n):
        env.step(q, np.array([0.6, 0.0, 0.0]))
    tau = WalkingConfig().smoothing_s
    x, y, yaw = env.robot_pose
    assert x == pytest.approx(_expected_distance(0.3, n / 30.0, tau), rel=0.05)
    assert abs(y) < 0.01 and abs(yaw) < 0.01
    for _ in range(n):
        env.step(q, np.array([0.0, 0.5, 0.0]))
    assert env.robot_pose[2] == pytest.approx(_expected_distance(0.5, n / 30.0, tau), rel=0.05)
    # Lateral moves to the robot's left, now rotated by the yaw turned so far.
    start = env.robot_pose
    for _ in range(n):
        env.step(q, np.array([0.0, 0.0, 1.0]))
    moved = env.robot_pose[:2] - start[:2]
    left = np.array([-np.sin(start[2]), np.cos(start[2])])
    assert float(moved @ left) == pytest.approx(0.5 * 3.0, rel=0.15)
    assert env.trial_log().walk_goal[-1].tolist() == [0.0, 0.0, 1.0]
