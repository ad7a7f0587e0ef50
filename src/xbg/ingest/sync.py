"""Put the 100 Hz robot state and the walking goal on the ~30 Hz camera clock.

The camera is the master clock: one episode row per camera frame. Per frame:
- joint positions and (already low-passed) currents are sampled at the frame time, by
  linear interpolation between the two bracketing state samples (``state_sampling=
  "interpolate"``, default) or as the latest sample at or before it (``"latest"``, what
  the reference's ``merge_asof`` does and what a live loop reads);
- the walking goal is held from its last sample (it is a command, not a signal); frames
  before its first sample get zeros (``walk_before_first="zero"``, default: no command
  yet means no walking) or are dropped (``"drop"``, the reference's behaviour);
- frames outside the state's time range, or inside a state gap, are dropped and counted;
- a camera gap (> ``gap_frames`` nominal periods) or any dropped frame starts a new
  segment, so no training window spans it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from xbg.spec.errors import DataError


@dataclass(frozen=True, kw_only=True)
class SyncConfig:
    camera_hz: float = 30.0
    state_sampling: Literal["interpolate", "latest"] = "interpolate"
    walk_before_first: Literal["zero", "drop"] = "zero"
    gap_frames: float = 2.0
    """A camera interval longer than this many nominal periods is a gap."""
    max_state_gap_s: float = 0.05
    """State intervals longer than this are gaps; frames inside one are dropped."""


@dataclass(kw_only=True)
class Synced:
    """State on the camera clock for the kept frames (``frame`` = index into the camera
    timestamps = the PNG number)."""

    frame: np.ndarray  # (N,) int64
    timestamp_s: np.ndarray  # (N,) float64
    joint_pos: np.ndarray  # (N, n_joints)
    current: np.ndarray  # (N, n_currents)
    walk: np.ndarray  # (N, 3)
    segment: np.ndarray  # (N,) int32
    report: dict[str, object] = field(default_factory=dict)


def check_increasing(ts: np.ndarray, *, source: str, field_name: str, allow_equal: bool = False) -> None:
    """Raise DataError at the first sample whose time goes backwards (or repeats)."""
    if not np.isfinite(ts).all():
        bad = int(np.argmax(~np.isfinite(ts)))
        raise DataError("non-finite timestamp", source=source, frame=bad, field=field_name)
    d = np.diff(ts)
    bad_mask = d < 0 if allow_equal else d <= 0
    if bad_mask.any():
        k = int(np.argmax(bad_mask)) + 1
        raise DataError(
            f"timestamps not increasing: t[{k - 1}]={ts[k - 1]:.6f} s, t[{k}]={ts[k]:.6f} s",
            source=source, frame=k, field=field_name,
        )  # fmt: skip


def sample_state(
    t_state: np.ndarray, values: np.ndarray, t_query: np.ndarray, mode: str
) -> tuple[np.ndarray, np.ndarray]:
    """Values (Q, n) at ``t_query`` and the skew (Q,) in s to the sample(s) used.

    ``t_query`` must lie within ``[t_state[0], t_state[-1]]``.
    """
    right = np.searchsorted(t_state, t_query, side="right")
    left = np.clip(right - 1, 0, len(t_state) - 1)
    if mode == "latest":
        return values[left], t_query - t_state[left]
    nxt = np.clip(right, 0, len(t_state) - 1)
    span = t_state[nxt] - t_state[left]
    w = np.where(span > 0, (t_query - t_state[left]) / np.where(span > 0, span, 1.0), 0.0)
    out = values[left] * (1.0 - w)[:, None] + values[nxt] * w[:, None]
    skew = np.minimum(t_query - t_state[left], t_state[nxt] - t_query)
    return out, np.abs(skew)


def segments(frame: np.ndarray, t: np.ndarray, config: SyncConfig) -> np.ndarray:
    """Segment id (N,) int32 of kept frames: a new segment starts after a camera gap or
    wherever frames in between were dropped."""
    if len(frame) == 0:
        return np.zeros(0, np.int32)
    breaks = (np.diff(t) > config.gap_frames / config.camera_hz) | (np.diff(frame) > 1)
    return np.concatenate([[0], np.cumsum(breaks)]).astype(np.int32)


def sync_to_camera(
    *,
    camera_t: np.ndarray,
    state_t: np.ndarray,
    joint_pos: np.ndarray,
    current: np.ndarray,
    walk_t: np.ndarray | None,
    walk: np.ndarray | None,
    config: SyncConfig,
    source: str,
) -> Synced:
    """Synchronise one recording. Inputs must already be checked for monotonic time."""
    n_cam = len(camera_t)
    frame = np.arange(n_cam)
    dup = np.concatenate([[False], np.diff(camera_t) == 0])
    keep = ~dup
    outside = (camera_t < state_t[0]) | (camera_t > state_t[-1])
    keep &= ~outside
    # Frames whose bracketing state samples are further apart than max_state_gap_s.
    right = np.clip(np.searchsorted(state_t, camera_t, side="right"), 1, len(state_t) - 1)
    in_state_gap = (state_t[right] - state_t[right - 1]) > config.max_state_gap_s
    in_state_gap &= ~outside
    keep &= ~in_state_gap
    before_walk = np.zeros(n_cam, bool)
    if walk_t is not None and len(walk_t) and config.walk_before_first == "drop":
        before_walk = camera_t < walk_t[0]
        keep &= ~before_walk

    idx = frame[keep]
    t = camera_t[idx]
    q, skew = sample_state(state_t, joint_pos, t, config.state_sampling)
    cur, _ = sample_state(state_t, current, t, config.state_sampling)
    if walk_t is None or walk is None or len(walk_t) == 0:
        w = np.zeros((len(idx), 3))
    else:
        j = np.searchsorted(walk_t, t, side="right") - 1
        w = np.where((j >= 0)[:, None], walk[np.clip(j, 0, None)], 0.0)

    segment = segments(idx, t, config)
    period = 1.0 / config.camera_hz

    cam_dt = np.diff(camera_t[~dup]) if n_cam > 1 else np.zeros(0)
    gaps = np.flatnonzero(cam_dt > config.gap_frames * period)
    report: dict[str, object] = {
        "camera_frames": int(n_cam),
        "frames_kept": int(len(idx)),
        "camera_rate_hz": float((n_cam - 1) / (camera_t[-1] - camera_t[0])) if n_cam > 1 else 0.0,
        "state_rate_hz": float((len(state_t) - 1) / (state_t[-1] - state_t[0])) if len(state_t) > 1 else 0.0,
        "state_sampling": config.state_sampling,
        "state_skew_ms": {
            "mean": float(skew.mean() * 1e3) if len(skew) else 0.0,
            "max": float(skew.max() * 1e3) if len(skew) else 0.0,
        },
        "duplicated_frames": [int(k) for k in frame[dup]],
        "frames_outside_state_range": int(outside.sum()),
        "frames_in_state_gaps": int(in_state_gap.sum()),
        "frames_before_first_walk_goal": int(
            (camera_t < walk_t[0]).sum() if walk_t is not None and len(walk_t) else n_cam
        ),
        "walk_before_first": config.walk_before_first,
        "frames_dropped_before_first_walk_goal": int(before_walk.sum()),
        "camera_gaps": [
            {"after_frame": int(frame[~dup][g]), "duration_s": float(cam_dt[g])} for g in gaps
        ],
        "segments": int(segment[-1] + 1) if len(segment) else 0,
    }
    if len(idx) == 0:
        raise DataError("no camera frame overlaps the robot state's time range", source=source)
    return Synced(frame=idx, timestamp_s=t, joint_pos=q, current=cur, walk=w, segment=segment, report=report)
