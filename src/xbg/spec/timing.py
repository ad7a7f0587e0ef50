"""Timing constants of XBG: camera clock, state clock, window geometry."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, kw_only=True)
class Timing:
    """Rates and window geometry (see the README's timing diagram).

    The camera is the master clock: an episode is a sequence of camera frames at
    ``camera_hz``. The network sees ``window_steps`` frames ``stride_frames`` apart
    (10 Hz) and predicts the state ``lookahead_steps`` strides after the newest one.
    """

    camera_hz: float = 30.0
    state_hz: float = 100.0
    window_steps: int = 16
    stride_frames: int = 3
    lookahead_steps: int = 10
    image_size: int = 224
    depth_clamp_mm: float = 4000.0

    @property
    def frame_dt_s(self) -> float:
        return 1.0 / self.camera_hz

    @property
    def window_span_frames(self) -> int:
        """Frames from the oldest to the newest step of a window (45 by default)."""
        return self.stride_frames * (self.window_steps - 1)

    @property
    def window_span_s(self) -> float:
        """Seconds from the first frame to the first full window (1.5 s): a policy's warm-up."""
        return self.window_span_frames / self.camera_hz

    @property
    def lookahead_frames(self) -> int:
        return self.stride_frames * self.lookahead_steps

    @property
    def first_command_s(self) -> float:
        """When a policy's first output is due (2.5 s): its first window fills at
        ``window_span_s`` and predicts the state ``lookahead`` later (the runner's "due" schedule)."""
        return (self.window_span_frames + self.lookahead_frames) / self.camera_hz


TIMING = Timing()


SCHEDULES = ("due", "now")
"""When a network's outputs are sent (``RunnerConfig.schedule``): each when the time it predicts
comes ("due", the default), or as soon as it exists ("now", the authors' runtime)."""
