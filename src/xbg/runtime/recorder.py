"""Record a control session into the episode dataset format (``xbg.dataset.EpisodeWriter``).

Frames are stored as the policy saw them: the model-size crops, millimetre depth, the
currents and joints read, and the walking goal fed back (the goal sent on the previous tick,
i.e. the command applied at that frame, the same meaning as in teleoperation recordings).
Ticks on which the policy did not run are not stored; the next stored frame starts a new
segment, so windows built from a recording never cross a fault. Repeated camera frames
(same stamp) are skipped: stored timestamps are strictly increasing.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from xbg.dataset.writer import EpisodeWriter, create_dataset
from xbg.runtime.runner import PreparedFrame, RunnerFrame
from xbg.spec.behaviours import behaviour_id
from xbg.spec.robot import RobotSpec


class SessionRecorder:
    """One episode per session; ``close`` makes it visible atomically, ``abort`` discards it."""

    def __init__(
        self,
        root: Path,
        episode_id: str,
        *,
        spec: RobotSpec,
        image_size: int,
        behaviour: str | None = None,
        meta: dict[str, Any] | None = None,
    ) -> None:
        create_dataset(Path(root), spec, image_size=image_size)
        self.behaviour_id = behaviour_id(behaviour)
        self.writer = EpisodeWriter(
            Path(root), episode_id, spec=spec,
            meta={"source": "xbg run", "behaviour": behaviour or "unknown", **(meta or {})},
        )  # fmt: skip
        self.segment = 0
        self._last_tick: int | None = None
        self._last_time_s: float | None = None
        self.frames = 0
        self.failures = 0
        """Frames the loop could not store (counted by the loop; the session goes on)."""

    def add(self, tick: int, frame: RunnerFrame, prepared: PreparedFrame) -> None:
        """Store the frame the policy consumed on loop tick ``tick``."""
        if self._last_time_s is not None and prepared.time_s <= self._last_time_s:
            return
        if self._last_tick is not None and tick != self._last_tick + 1:
            self.segment += 1
        self.writer.append(
            timestamp_s=prepared.time_s,
            rgb=prepared.rgb_u8,
            depth_mm=prepared.depth_mm,
            joint_pos_rad=np.asarray(frame.joint_pos_rad, np.float32),
            motor_current=np.asarray(frame.motor_current, np.float32),
            walk_goal=np.asarray(frame.walk_goal, np.float32),
            behaviour_id=self.behaviour_id,
            segment=self.segment,
        )
        self._last_tick = tick
        self._last_time_s = prepared.time_s
        self.frames += 1

    def close(self, **meta: Any) -> Path | None:
        """Finalise; an empty session leaves nothing behind and returns None."""
        if self.frames == 0:
            self.writer.abort()
            return None
        return self.writer.close(**meta)
