"""Record a control session into the episode dataset format (``xbg.dataset.EpisodeWriter``).

Frames are stored as the policy saw them: the model-size crops, millimetre depth, the
currents and joints read, and the walking goal fed back (the goal sent on the previous tick,
i.e. the command applied at that frame, the same meaning as in teleoperation recordings).
Beside them, in ``command_fields``, what came of the frame on its tick: the policy's proposal
before the safety gate, what the gate sent, and the gate's mode (``xbg view`` shows them).
Ticks on which the policy did not run are not stored; the next stored frame starts a new
segment, so windows built from a recording never cross a fault. Repeated camera frames
(same stamp) are skipped: stored timestamps are strictly increasing.
"""

from __future__ import annotations

import logging
import queue
import threading
from pathlib import Path
from typing import Any

import numpy as np

from xbg.dataset.schema import FrameField
from xbg.dataset.writer import EpisodeWriter, create_dataset
from xbg.runtime.gate import ACTIVE, DISARMED, HOLD
from xbg.runtime.runner import PreparedFrame, RunnerFrame
from xbg.spec.behaviours import behaviour_id
from xbg.spec.control import Command
from xbg.spec.robot import RobotSpec

log = logging.getLogger(__name__)

GATE_MODE_CODES = {DISARMED: 0, HOLD: 1, ACTIVE: 2}
"""``gate_mode`` values."""


def command_fields(spec: RobotSpec) -> dict[str, FrameField]:
    """The per-frame fields of a recorded session beyond the episode schema: what the tick that
    consumed the frame proposed and sent."""
    fields = [
        FrameField(name="proposed", dtype="bool", shape=(), unit="1",
                   doc="the policy proposed on this tick (False: warm-up, nothing to propose yet)"),
        FrameField(name="proposal", dtype="float32", shape=(spec.target_dim,), unit="as joint_pos_rad, walk_goal",
                   doc="the policy's [joints, walking goal] before the safety gate; zeros where proposed is False"),
        FrameField(name="sent_joint_ref_rad", dtype="float32", shape=(spec.n_joints,), unit="rad",
                   doc="the joint references the gate sent on this tick"),
        FrameField(name="sent_walk_goal", dtype="float32", shape=(spec.n_walk,), unit="1 (in [-1, 1])",
                   doc="the walking goal the gate sent on this tick"),
        FrameField(name="gate_mode", dtype="int8", shape=(), unit="id", doc="0 DISARMED, 1 HOLD, 2 ACTIVE"),
    ]  # fmt: skip
    return {f.name: f for f in fields}


class SessionRecorder:
    """One episode per session; ``close`` makes it visible atomically, ``abort`` discards it.

    Frames are written off the control thread: ``add`` only queues a copy (at most
    ``max_pending_frames``), a writer thread appends them, so a slow or failing disk never costs
    the loop a deadline. A frame that finds the queue full is dropped (``dropped``) and the next
    one starts a new segment. The first write error stops the recording (``error``); the frames
    written before it are kept and finalised by ``close``, which records the error and the drops
    in the episode's metadata.
    """

    def __init__(
        self,
        root: Path,
        episode_id: str,
        *,
        spec: RobotSpec,
        image_size: int,
        behaviour: str | None = None,
        meta: dict[str, Any] | None = None,
        max_pending_frames: int = 90,
    ) -> None:
        create_dataset(Path(root), spec, image_size=image_size)
        self.behaviour_id = behaviour_id(behaviour)
        self.spec = spec
        self.writer = EpisodeWriter(
            Path(root), episode_id, spec=spec, extra_fields=command_fields(spec),
            meta={"source": "xbg run", "behaviour": behaviour or "unknown", **(meta or {})},
        )  # fmt: skip
        self.segment = 0
        self._last_tick: int | None = None
        self._last_time_s: float | None = None
        self.frames = 0
        """Frames written (by the writer thread)."""
        # Frames not stored, counted apart by each thread (a shared ``+=`` could lose a count):
        # refused by ``add`` (queue full, or the writer stopped) and discarded by the writer.
        self._refused = 0
        self._discarded = 0
        self.error: str | None = None
        """The write error that stopped the recording, None while it records."""
        self.failures = 0
        """Frames whose ``add`` raised (counted by the loop; the session goes on)."""
        self._pending: queue.Queue[dict[str, Any] | None] = queue.Queue(maxsize=max_pending_frames)
        self._thread = threading.Thread(target=self._drain, name="xbg-recorder", daemon=True)
        self._thread.start()

    def add(self, tick: int, frame: RunnerFrame, prepared: PreparedFrame, *, proposal: np.ndarray | None,
            command: Command | None) -> None:  # fmt: skip
        """Queue the frame the policy consumed on loop tick ``tick``, with that tick's
        ``proposal`` ((target_dim,) or None) and the gate's ``command`` (None: nothing sent);
        never blocks."""
        if self._last_time_s is not None and prepared.time_s <= self._last_time_s:
            return
        if self.error is not None:
            self._refused += 1
            return
        segment = self.segment + int(self._last_tick is not None and tick != self._last_tick + 1)
        row = {
            "timestamp_s": prepared.time_s, "rgb": np.array(prepared.rgb_u8), "depth_mm": np.array(prepared.depth_mm),
            "joint_pos_rad": np.array(frame.joint_pos_rad, np.float32),
            "motor_current": np.array(frame.motor_current, np.float32),
            "walk_goal": np.array(frame.walk_goal, np.float32), "behaviour_id": self.behaviour_id, "segment": segment,
            "proposed": proposal is not None,
            "proposal": np.zeros(self.spec.target_dim, np.float32) if proposal is None else np.array(proposal, np.float32),
            "sent_joint_ref_rad": (np.zeros(self.spec.n_joints, np.float32) if command is None
                                   else np.array(command.joint_ref_rad, np.float32)),
            "sent_walk_goal": (np.zeros(self.spec.n_walk, np.float32) if command is None
                               else np.array(command.walk_goal, np.float32)),
            "gate_mode": GATE_MODE_CODES[DISARMED if command is None else command.mode],
        }  # fmt: skip
        try:
            self._pending.put_nowait(row)
        except queue.Full:  # the disk is slower than the camera: drop; the next stored frame starts a segment
            self._refused += 1
            return
        self.segment = segment
        self._last_tick = tick
        self._last_time_s = prepared.time_s

    @property
    def dropped(self) -> int:
        """Frames not stored: the writer fell ``max_pending_frames`` behind, or had stopped."""
        return self._refused + self._discarded

    def _drain(self) -> None:
        while (row := self._pending.get()) is not None:
            if self.error is not None:
                self._discarded += 1
                continue
            try:
                self.writer.append(**row)
                self.frames += 1
            except Exception as exc:  # disk full, I/O error: stop recording, keep what is written
                self.error = f"{type(exc).__name__}: {exc}"
                self._discarded += 1
                log.error("recording stopped after %d frames (%s); the session goes on", self.frames, self.error)

    def close(self, **meta: Any) -> Path | None:
        """Write the queued frames and finalise; an empty recording leaves nothing behind and
        returns None. After a write error the frames before it are finalised, with
        ``recording_error`` and ``frames_dropped`` in the metadata."""
        self._pending.put(None)
        self._thread.join()
        if self.frames == 0:
            self.writer.abort()
            return None
        if self.error is not None or self.dropped:
            meta = {**meta, "recording_error": self.error, "frames_dropped": self.dropped}
        return self.writer.close(**meta)
