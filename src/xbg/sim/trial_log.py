"""The record of one simulated trial: poses over time, the input of the success predicates.

All arrays have T rows, one per 30 Hz frame (the reset frame included). World frame: x, y
on the floor, z up, metres; yaw in rad.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np


@dataclass(frozen=True, kw_only=True)
class TrialLog:
    """Args (shapes):
    time_s (T,); base_pose (T, 3) robot x, y, yaw; robot_palm (T, 2, 3) [left, right];
    robot_shoulder (T, 2, 3) [left, right]; human_xy (T, 2); human_heading (T,);
    human_palm (T, 2, 3) [right, left]; box_pos (T, 3); box_held (T,) bool (human holds it);
    box_on_robot (T,) bool (touches the robot's arms); box_on_floor (T,) bool;
    walk_goal (T, 3) as applied (clipped to [-1, 1]); joint_pos_rad (T, 21).
    """

    time_s: np.ndarray
    base_pose: np.ndarray
    robot_palm: np.ndarray
    robot_shoulder: np.ndarray
    human_xy: np.ndarray
    human_heading: np.ndarray
    human_palm: np.ndarray
    box_pos: np.ndarray
    box_held: np.ndarray
    box_on_robot: np.ndarray
    box_on_floor: np.ndarray
    walk_goal: np.ndarray
    joint_pos_rad: np.ndarray

    def __len__(self) -> int:
        return len(self.time_s)

    def window(self, t0_s: float, t1_s: float) -> np.ndarray:
        """Boolean mask (T,) of frames with ``t0_s <= time_s < t1_s``."""
        return (self.time_s >= t0_s) & (self.time_s < t1_s)


class TrialRecorder:
    """Collects one row per frame and freezes them into a ``TrialLog``."""

    def __init__(self) -> None:
        self.rows: dict[str, list[np.ndarray]] = {f.name: [] for f in fields(TrialLog)}

    def add(self, **row: np.ndarray | float | bool) -> None:
        for name, values in self.rows.items():
            values.append(np.asarray(row[name]))

    def log(self) -> TrialLog:
        return TrialLog(**{name: np.stack(values) if values else np.zeros((0,)) for name, values in self.rows.items()})
