"""Robot layouts, timing constants and error types: the one source of truth (numpy only)."""

from xbg.spec.errors import CheckpointError, DataError, XbgError
from xbg.spec.robot import ERGOCUB, ICUB_SIM, CameraSpec, RobotSpec, robot_spec
from xbg.spec.timing import TIMING, Timing

__all__ = [
    "CameraSpec",
    "CheckpointError",
    "DataError",
    "ERGOCUB",
    "ICUB_SIM",
    "RobotSpec",
    "TIMING",
    "Timing",
    "XbgError",
    "robot_spec",
]
