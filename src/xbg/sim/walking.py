"""The walking coordinator as the simulator applies it: goal -> base velocity, head sway.

As on ergoCub: the walking controller multiplies each of the 3 goal
values ``[forward, yaw_rate, lateral]`` in [-1, 1] by the spec's ``walk_goal_scaling`` (0.5 m/s,
1.0 rad/s, 0.5 m/s) and gives them to a unicycle: forward along the robot's heading, lateral to
its left, yaw rate about the vertical. It has no dead-band of its own: XBG's
(``xbg.spec.limits.WALK_DEADBAND``) is on the network's outputs (``runtime.gate``), and a
teleoperator's joypad has its own 0.05 dead-zone (``joypad_goal``). The real planner smooths velocity changes; here a first-order lag
with ``smoothing_s`` does that, so a carried box feels accelerations a walking robot would produce.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from xbg.spec.robot import ICUB_SIM, RobotSpec


JOYPAD_DEADZONE = 0.05
"""The ergoCub ``JoypadModule``'s dead-zone, in the stick's full-scale fraction (§9.4)."""


@dataclass(frozen=True, kw_only=True)
class WalkingConfig:
    smoothing_s: float = 0.35
    sway_amp_rad: float = 0.025  # neck roll amplitude at full forward speed
    step_hz: float = 1.6  # head sway frequency while walking


def joypad_goal(stick: np.ndarray, deadzone: float = JOYPAD_DEADZONE) -> np.ndarray:
    """(3,) goal a joypad sends for stick deflections ``stick`` in [-1, 1]: 0 within
    ``deadzone``, beyond it ``(|x| - deadzone) / (1 - deadzone)`` with the stick's sign."""
    x = np.clip(np.asarray(stick, np.float64), -1.0, 1.0)
    return np.sign(x) * np.maximum(np.abs(x) - deadzone, 0.0) / (1.0 - deadzone)


class WalkingCoordinator:
    """Turns the 30 Hz goal into body-frame velocities ``(v_fwd m/s, yaw_rate rad/s, v_lat m/s)``."""

    def __init__(self, spec: RobotSpec = ICUB_SIM, config: WalkingConfig | None = None) -> None:
        self.config = config or WalkingConfig()
        self.scaling = np.asarray(spec.walk_goal_scaling, np.float64)
        self.velocity = np.zeros(3)
        self.applied_goal = np.zeros(3)
        self.sway_phase = 0.0

    def reset(self) -> None:
        self.velocity[:] = 0.0
        self.applied_goal[:] = 0.0
        self.sway_phase = 0.0

    def set_goal(self, walk_goal: np.ndarray) -> np.ndarray:
        """Apply a new goal; returns it clipped to [-1, 1], non-finite values 0 (what the robot acts on)."""
        self.applied_goal = np.clip(np.nan_to_num(np.asarray(walk_goal, np.float64)), -1.0, 1.0)
        return self.applied_goal.copy()

    def advance(self, dt_s: float) -> np.ndarray:
        """Move the smoothed velocity towards the commanded one by ``dt_s``; returns (3,)."""
        target = self.applied_goal * self.scaling
        alpha = 1.0 - np.exp(-dt_s / self.config.smoothing_s)
        self.velocity += alpha * (target - self.velocity)
        speed = float(np.hypot(self.velocity[0], self.velocity[2]) + 0.1 * abs(self.velocity[1]))
        self.sway_phase += 2 * np.pi * self.config.step_hz * dt_s * (speed > 0.02)
        return self.velocity.copy()

    def head_sway_rad(self) -> tuple[float, float]:
        """(neck_roll, neck_pitch) offsets: side-to-side sway at step rate, bob at twice it."""
        level = min(float(np.hypot(self.velocity[0], self.velocity[2])) / 0.5, 1.0)
        a = self.config.sway_amp_rad * level
        return a * float(np.sin(self.sway_phase)), 0.4 * a * float(np.sin(2 * self.sway_phase))


def world_velocity(velocity_body: np.ndarray, yaw_rad: float) -> tuple[float, float, float]:
    """Body (fwd, yaw_rate, lat) -> world (vx, vy, yaw_rate)."""
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    fwd, yaw_rate, lat = velocity_body
    return float(c * fwd - s * lat), float(s * fwd + c * lat), float(yaw_rate)
