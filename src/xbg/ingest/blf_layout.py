"""Names of the robot-logger layout (``YarpRobotLoggerDevice``; docs/data.md)."""

from __future__ import annotations

ROOT_GROUP = "robot_logger_device"
JOINT_POSITIONS = "joints_state/positions"
MOTOR_CURRENTS = "motors_state/currents"
CAMERA_RGB = "camera/realsense/rgb"
CAMERA_DEPTH = "camera/realsense/depth"
WALK_GOAL = "joypad"
SKIPPED_GROUPS = ("#refs#", "log")
MAT73_HEADER_BYTES = 512

# The 43-joint list of the ergoCubSN000 logger configuration, in logger order.
LOGGER_JOINTS: tuple[str, ...] = (
    "neck_pitch", "neck_roll", "neck_yaw", "camera_tilt",
    "torso_pitch", "torso_roll", "torso_yaw",
    "l_shoulder_pitch", "l_shoulder_roll", "l_shoulder_yaw", "l_elbow",
    "l_wrist_roll", "l_wrist_pitch", "l_wrist_yaw",
    "l_thumb_add", "l_thumb_oc", "l_index_oc", "l_middle_oc", "l_ring_pinky_oc",
    "r_shoulder_pitch", "r_shoulder_roll", "r_shoulder_yaw", "r_elbow",
    "r_wrist_roll", "r_wrist_pitch", "r_wrist_yaw",
    "r_thumb_add", "r_thumb_oc", "r_index_oc", "r_middle_oc", "r_ring_pinky_oc",
    "l_hip_pitch", "l_hip_roll", "l_hip_yaw", "l_knee", "l_ankle_pitch", "l_ankle_roll",
    "r_hip_pitch", "r_hip_roll", "r_hip_yaw", "r_knee", "r_ankle_pitch", "r_ankle_roll",
)  # fmt: skip


def rgb_dir(recording: str) -> str:
    return f"{recording}_realsense_rgb"


def depth_dir(recording: str) -> str:
    return f"{recording}_realsense_depth"


def image_name(k: int) -> str:
    """Frame ``k`` (0-based, as the logger writes it) of either image folder."""
    return f"img_{k}.png"
