"""The small interface every robot backend offers the loop (its ``Observation``: ``xbg.spec.control``).

Every timestamp is on the loop's clock (``Clock.now_s``); a backend whose middleware has its
own clock converts at the boundary, keeping each sample's age. Images are converted to the
training conventions at the boundary too: RGB channel order, depth in uint16 millimetres.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from xbg.spec.control import Observation
from xbg.spec.errors import XbgError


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
