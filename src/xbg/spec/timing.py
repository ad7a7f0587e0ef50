"""Timing constants of XBG: camera clock, state clock, window geometry."""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True, kw_only=True)
class Timing:
    """Rates and window geometry (see the README timing diagram).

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


DEFAULT_SCHEDULE = "due"
"""When a policy's outputs are sent by default (``RunnerConfig.schedule``; see ``schedule_early_s``)."""

NAMED_CHUNK_MIXES = ("mean", "shortest", "longest")
CHUNK_MIXES = (*NAMED_CHUNK_MIXES, "recent-S")
"""What a chunk network sends at each tick (``RunnerConfig.chunk_mix``; ``chunk_mix_weights``);
"recent-S" stands for a number S of seconds, e.g. "recent-0.3"."""

DEFAULT_CHUNK_MIX = "mean"
"""A chunk network's mix by default (``chunk_mixes``)."""


def chunk_mixes(chunk_mix: str) -> tuple[str, str]:
    """``(joints, walking)`` mixes of a ``RunnerConfig.chunk_mix``: "MIX" for both, or
    "JOINTS/WALKING" (e.g. "mean/longest"), each one of ``CHUNK_MIXES``; ValueError otherwise."""
    parts = chunk_mix.split("/")
    if len(parts) == 1:
        parts *= 2
    if len(parts) != 2 or any(p not in NAMED_CHUNK_MIXES and _recent_halflife_s(p) is None for p in parts):
        raise ValueError(f"chunk_mix must be one of {CHUNK_MIXES} (S seconds > 0) or JOINTS/WALKING of two of them, "
                         f"got {chunk_mix!r}")
    return parts[0], parts[1]


def chunk_mix_weights(mix: str, horizons_s: list[float]) -> list[float]:
    """The weights a mix gives the predictions due at one tick, one per chunk step, the
    shortest horizon (the newest window's) first: "mean" all 1, "shortest" and "longest" 1 for
    their step and 0 elsewhere, "recent-S" halving every S seconds of horizon past the
    shortest (between "shortest", S -> 0, and "mean", S -> inf)."""
    halflife_s = _recent_halflife_s(mix)
    if halflife_s is not None:
        return [0.5 ** ((h - horizons_s[0]) / halflife_s) for h in horizons_s]
    n = len(horizons_s)
    if mix == "mean":
        return [1.0] * n
    if mix in ("shortest", "longest"):
        one = 0 if mix == "shortest" else n - 1
        return [float(k == one) for k in range(n)]
    raise ValueError(f"chunk mix must be one of {CHUNK_MIXES}, got {mix!r}")


def _recent_halflife_s(mix: str) -> float | None:
    """S of a "recent-S" mix (S seconds > 0, finite); None for anything else."""
    head, _, seconds = mix.partition("-")
    try:
        halflife_s = float(seconds)
    except ValueError:
        return None
    return halflife_s if head == "recent" and 0 < halflife_s < math.inf else None


def schedule_early_s(schedule: str) -> float:
    """Seconds before its time a ``RunnerConfig.schedule`` sends an output: 0 for "due", S for
    "due-S", inf for "now"; ValueError for anything else."""
    if schedule == "now":
        return math.inf
    if schedule == "due":
        return 0.0
    head, _, seconds = schedule.partition("-")
    try:
        early_s = float(seconds)
    except ValueError:
        early_s = math.nan
    if head != "due" or not 0 < early_s < math.inf:
        raise ValueError(f"schedule must be 'due', 'now' or 'due-S' (S seconds > 0), got {schedule!r}")
    return early_s
