"""Upper-body layouts of the robots XBG drives.

XBG controls 21 upper-body joints, reads 8 arm motor currents and emits a 3-value walking
goal ``[forward, yaw_rate, lateral]`` in [-1, 1], in the authors' order. Every stage
(ingest, dataset, model, simulator, safety gate) reads these tuples; nothing else lists
joint names. A second robot is another ``RobotSpec`` with the same XBG names and a mapping
to its own model's joint names (``model_joint_names``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

XBG_JOINTS: tuple[str, ...] = (
    "neck_pitch", "neck_roll", "neck_yaw", "camera_tilt",
    "torso_pitch", "torso_roll", "torso_yaw",
    "l_shoulder_pitch", "l_shoulder_roll", "l_shoulder_yaw", "l_elbow",
    "l_wrist_roll", "l_wrist_pitch", "l_wrist_yaw",
    "r_shoulder_pitch", "r_shoulder_roll", "r_shoulder_yaw", "r_elbow",
    "r_wrist_roll", "r_wrist_pitch", "r_wrist_yaw",
)  # fmt: skip
"""The 21 joint positions in the reference's ``upper_body`` order (state and target)."""

CURRENT_JOINTS: tuple[str, ...] = (
    "l_shoulder_pitch", "l_shoulder_roll", "l_shoulder_yaw", "l_elbow",
    "r_shoulder_pitch", "r_shoulder_roll", "r_shoulder_yaw", "r_elbow",
)  # fmt: skip
"""The 8 arm motor currents, in the reference's order (state indices 0-7)."""

WALK_NAMES: tuple[str, ...] = ("forward", "yaw_rate", "lateral")
"""Walking goal sent to ``/walking-coordinator/goal:i``, each in [-1, 1]."""


@dataclass(frozen=True, kw_only=True)
class CameraSpec:
    """Head RGB-D camera. Depth is aligned to RGB."""

    name: str
    width_px: int
    height_px: int
    rate_hz: float
    vertical_fov_deg: float
    depth_min_m: float
    depth_max_m: float


REALSENSE_D450 = CameraSpec(
    name="realsense_d450", width_px=640, height_px=480, rate_hz=30.0,
    vertical_fov_deg=58.0, depth_min_m=0.2, depth_max_m=10.0,
)  # fmt: skip


@dataclass(frozen=True, kw_only=True)
class RobotSpec:
    """One robot's XBG layout: joints, limits, currents, walking goal and camera.

    Arrays are indexed like ``joint_names``. Limits are in rad and rad/s.
    """

    name: str
    joint_names: tuple[str, ...] = XBG_JOINTS
    model_joint_names: tuple[str, ...] = XBG_JOINTS
    pos_min_rad: tuple[float, ...]
    pos_max_rad: tuple[float, ...]
    vel_max_rad_s: tuple[float, ...]
    current_joints: tuple[str, ...] = CURRENT_JOINTS
    current_unit: str = "raw"
    walk_names: tuple[str, ...] = WALK_NAMES
    walk_goal_scaling: tuple[float, float, float] = (0.5, 1.0, 0.5)
    camera: CameraSpec = field(default=REALSENSE_D450)

    def __post_init__(self) -> None:
        n = len(self.joint_names)
        for name in ("model_joint_names", "pos_min_rad", "pos_max_rad", "vel_max_rad_s"):
            if len(getattr(self, name)) != n:
                raise ValueError(f"{self.name}: {name} has {len(getattr(self, name))} entries, expected {n}")
        if any(lo >= hi for lo, hi in zip(self.pos_min_rad, self.pos_max_rad, strict=True)):
            raise ValueError(f"{self.name}: every pos_min_rad must be below pos_max_rad")
        if any(v <= 0 for v in self.vel_max_rad_s):
            raise ValueError(f"{self.name}: vel_max_rad_s must be positive")
        missing = set(self.current_joints) - set(self.joint_names)
        if missing:
            raise ValueError(f"{self.name}: current joints {sorted(missing)} are not joints")

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    @property
    def n_currents(self) -> int:
        return len(self.current_joints)

    @property
    def n_walk(self) -> int:
        return len(self.walk_names)

    @property
    def state_dim(self) -> int:
        """State vector per step: currents, joint positions, walking goal (32)."""
        return self.n_currents + self.n_joints + self.n_walk

    @property
    def target_dim(self) -> int:
        """Target vector: joint positions then walking goal (24)."""
        return self.n_joints + self.n_walk

    @property
    def state_names(self) -> tuple[str, ...]:
        return (
            tuple(f"current/{j}" for j in self.current_joints)
            + tuple(f"joint_pos/{j}" for j in self.joint_names)
            + tuple(f"walk/{w}" for w in self.walk_names)
        )

    @property
    def target_names(self) -> tuple[str, ...]:
        return self.state_names[self.n_currents :]

    def limits_rad(self) -> tuple[np.ndarray, np.ndarray]:
        """``(pos_min, pos_max)`` as float64 arrays of shape (n_joints,)."""
        return np.asarray(self.pos_min_rad, np.float64), np.asarray(self.pos_max_rad, np.float64)

    def to_model_name(self, xbg_name: str) -> str:
        return self.model_joint_names[self.joint_names.index(xbg_name)]


def _deg(*values: float) -> tuple[float, ...]:
    return tuple(float(np.deg2rad(v)) for v in values)


# ergoCub position limits, degrees. Neck, torso, shoulder pitch/roll and wrist come from the
# ergoCubSN001 motor-control user limits (robotology/robots-configuration); shoulder yaw, elbow and
# camera tilt are not in that table and are conservative assumptions (marked *).
_ERGOCUB_LIMITS_DEG = {
    "neck_pitch": (-42, 20), "neck_roll": (-25, 25), "neck_yaw": (-43, 43),
    "camera_tilt": (-30, 30),  # *
    "torso_pitch": (-18, 45), "torso_roll": (-23, 23), "torso_yaw": (-30, 30),
    "shoulder_pitch": (-130, 14), "shoulder_roll": (0, 130),
    "shoulder_yaw": (-50, 77), "elbow": (0, 100),  # *
    "wrist_roll": (-90, 90), "wrist_pitch": (-20, 30), "wrist_yaw": (-20, 20),
}  # fmt: skip
# jntVelMax of ergoCubSN001: 120 deg/s shoulders/elbow/torso, 90 wrist, 50 neck (camera: *).
_ERGOCUB_VEL_DEG_S = {"neck": 50, "camera": 50, "torso": 120, "shoulder": 120, "elbow": 120, "wrist": 90}

# iCub (icub-models iCubGazeboV2_7) position limits, degrees, as in its URDF; the simulator
# checks them against the model it loads. camera_tilt is the eye tilt added by the simulator.
_ICUB_LIMITS_DEG = {
    "neck_pitch": (-40, 22), "neck_roll": (-20, 20), "neck_yaw": (-50, 50),
    "camera_tilt": (-30, 30),
    "torso_pitch": (-20, 70), "torso_roll": (-30, 30), "torso_yaw": (-50, 50),
    "shoulder_pitch": (-95.5, 10), "shoulder_roll": (0, 160.8),
    "shoulder_yaw": (-37, 80), "elbow": (15, 106),
    "wrist_roll": (-60, 60), "wrist_pitch": (-80, 25), "wrist_yaw": (-20, 25),
}  # fmt: skip


def _part(joint: str) -> str:
    return joint[2:] if joint[:2] in ("l_", "r_") else joint


def _limits(table: dict[str, tuple[float, float]]) -> tuple[tuple[float, ...], tuple[float, ...]]:
    lo = _deg(*(table[_part(j)][0] for j in XBG_JOINTS))
    hi = _deg(*(table[_part(j)][1] for j in XBG_JOINTS))
    return lo, hi


def _velocities(table: dict[str, int]) -> tuple[float, ...]:
    return _deg(*(table[_part(j).split("_")[0]] for j in XBG_JOINTS))


ERGOCUB = RobotSpec(
    name="ergocub",
    pos_min_rad=_limits(_ERGOCUB_LIMITS_DEG)[0],
    pos_max_rad=_limits(_ERGOCUB_LIMITS_DEG)[1],
    vel_max_rad_s=_velocities(_ERGOCUB_VEL_DEG_S),
)

ICUB_SIM = RobotSpec(
    name="icub_sim",
    model_joint_names=tuple(
        j.replace("wrist_roll", "wrist_prosup").replace("camera_tilt", "eyes_tilt") for j in XBG_JOINTS
    ),
    pos_min_rad=_limits(_ICUB_LIMITS_DEG)[0],
    pos_max_rad=_limits(_ICUB_LIMITS_DEG)[1],
    vel_max_rad_s=_velocities(_ERGOCUB_VEL_DEG_S),
    current_unit="sim_A",
)

_SPECS = {spec.name: spec for spec in (ERGOCUB, ICUB_SIM)}
ROBOTS = tuple(sorted(_SPECS))
"""The names ``robot_spec`` knows."""


def robot_spec(name: str) -> RobotSpec:
    """The registered spec called ``name`` (``ergocub`` or ``icub_sim``)."""
    try:
        return _SPECS[name]
    except KeyError:
        raise KeyError(f"unknown robot spec {name!r}; known: {sorted(_SPECS)}") from None
