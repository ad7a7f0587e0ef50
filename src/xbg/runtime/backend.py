"""The small interface every robot backend offers the loop, and the observation it returns.

Every timestamp is on the loop's clock (``Clock.now_s``); a backend whose middleware has its
own clock converts at the boundary, keeping each sample's age. Images are converted to the
training conventions at the boundary too: RGB channel order, depth in uint16 millimetres.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from xbg.spec.errors import XbgError


@dataclass(frozen=True, kw_only=True)
class Observation:
    """One read of the robot.

    Attributes:
        rgb: uint8 (H, W, 3), R, G, B order, any camera size.
        depth_mm: uint16 (H, W) millimetres aligned to ``rgb``, 0 = no data.
        camera_stamp_s: capture time of ``rgb`` on the loop clock [s].
        depth_stamp_s: capture time of ``depth_mm`` on the loop clock [s].
        joint_pos_rad: (n_joints,) measured positions in ``spec.joint_names`` order [rad].
        motor_current: (n_currents,) arm currents, already low-passed like training.
        joint_stamp_s: time of the joint-state sample on the loop clock [s].
        camera_ok / joint_ok: the middleware's own return code for the last read; a False
            read may still carry old data (YARP fills buffers with the previous sample).
    """

    rgb: np.ndarray
    depth_mm: np.ndarray
    camera_stamp_s: float
    depth_stamp_s: float
    joint_pos_rad: np.ndarray
    motor_current: np.ndarray
    joint_stamp_s: float
    camera_ok: bool = True
    joint_ok: bool = True
    frame_time_s: float | None = None
    """The camera's own frame time, used for the window geometry (``None``: ``camera_stamp_s``).
    The simulator sets its world time: the world pauses while the loop is late, so a slow
    tick is not a dropped frame there, while on the robot it is."""
    extra: dict[str, np.ndarray] = field(default_factory=dict)
    """Backend-specific arrays to record (e.g. simulator state)."""


class Backend(Protocol):
    """A robot the loop can drive: read an observation, send one command, close."""

    def read(self) -> Observation:
        """The newest observation. May raise (the loop turns that into HOLD)."""
        ...

    def send(self, joint_ref_rad: np.ndarray, walk_goal: np.ndarray) -> None:
        """Send (n_joints,) joint references [rad] and the 3 walking values in [-1, 1].

        Raises ``BackendWriteError`` when any part of the command failed to go out.
        """
        ...

    def close(self) -> None: ...


class BackendWriteError(XbgError):
    """A command (or one part of a multi-part command) did not reach the robot."""


class BackendUnavailableError(XbgError):
    """A backend's middleware cannot be used here (e.g. YARP bindings not installed)."""
