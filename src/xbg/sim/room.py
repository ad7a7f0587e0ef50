"""Where the room stands in the world: its pose, and the points of its frame in the world's.

Every scene starts with the robot at the centre of a 12 m room (``ROOM_HALF_M``), facing +x.
A chained scene (blending, ``Scene.sample("sequence")``) walks the robot on from wherever its
last interaction left it, and the first blending chain walked it 17 m: out through a wall,
into a world without floor or walls, where a policy trained in the room stopped responding
(observed: the demo's policy answered none of the chain's interactions from the twelfth on,
the scripted operator carried a box into a wall). So at the start of each segment after the
first, ``SimEnv`` places the room around the robot again as at a scene's start: room pose =
base pose. The camera sees the background change once, between two interactions; a scene
of one behaviour never moves its room.

The room (floor, walls, lights, side camera) is one mocap body (``xbg.sim.world``); the
clutter and the passer-by's path are given in the room's frame.
"""

from __future__ import annotations

import numpy as np


def room_to_world(pose: np.ndarray, xy: tuple[float, float] | np.ndarray) -> np.ndarray:
    """Floor points ``xy`` (..., 2) m of a room at ``pose`` (x m, y m, yaw rad) in the world (..., 2)."""
    x, y, yaw = (float(v) for v in pose)
    c, s = np.cos(yaw), np.sin(yaw)
    p = np.asarray(xy, np.float64)
    return np.stack([x + c * p[..., 0] - s * p[..., 1], y + s * p[..., 0] + c * p[..., 1]], axis=-1)


def yaw_quat(yaw_rad: float) -> np.ndarray:
    """The quaternion (4,) [w, x, y, z] of a turn by ``yaw_rad`` about +z."""
    return np.array([np.cos(yaw_rad / 2), 0.0, 0.0, np.sin(yaw_rad / 2)])
