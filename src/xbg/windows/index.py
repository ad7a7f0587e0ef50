"""The pure window index function (numpy only), exhaustively tested.

Timing at the 30 Hz camera clock, ``stride`` = 3 frames (10 Hz), ``steps`` = 16,
``lookahead`` = 10 steps::

    frame   l-45  l-42  ...  l-3   l     ...   l+30
    input    x     x    ...   x    x                  16 steps, every 3rd frame
    target                                      y     lookahead 10 steps = 30 frames = 1.0 s

``l`` (the newest input frame) takes every frame value for which the whole span
``[l - stride*(steps-1), l + stride*lookahead]`` lies inside one segment of one episode, so
all three phases of the 10 Hz subsampling are samples and no window crosses an episode
boundary or a gap.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def window_index(segments: Sequence[np.ndarray], *, steps: int, stride: int, lookahead: int,
                 labelled: Sequence[np.ndarray | None] | None = None) -> np.ndarray:
    """All windows of all episodes.

    Args:
        segments: per episode, the (T_e,) segment id of every frame (non-decreasing).
        steps, stride, lookahead: window geometry in steps and frames per step.
        labelled: per episode, None or a (T_e,) bool: the frames that carry their own target
            (an operator's branch label, ``relabel_at``). Such an episode shows a policy
            driving, so its own future is no target: its windows end only at labelled frames
            and need no frames after them.

    Returns:
        int64 (N, 2): rows ``(episode_index, last_frame)`` in episode then frame order.
    """
    if steps < 1 or stride < 1 or lookahead < 0:
        raise ValueError(f"need steps >= 1, stride >= 1, lookahead >= 0; got {steps}, {stride}, {lookahead}")
    back = stride * (steps - 1)
    ahead = stride * lookahead
    rows = []
    for e, seg in enumerate(segments):
        seg = np.asarray(seg)
        if seg.ndim != 1:
            raise ValueError(f"episode {e}: segment ids must be 1-D, got shape {seg.shape}")
        if len(seg) and np.any(np.diff(seg) < 0):
            raise ValueError(f"episode {e}: segment ids must be non-decreasing")
        flags = None if labelled is None or labelled[e] is None else np.asarray(labelled[e], bool)
        if flags is not None and flags.shape != seg.shape:
            raise ValueError(f"episode {e}: labelled flags {flags.shape} do not match segment ids {seg.shape}")
        # Boundaries of contiguous runs of equal segment id.
        starts = np.flatnonzero(np.concatenate([[True], seg[1:] != seg[:-1]])) if len(seg) else np.zeros(0, int)
        ends = np.concatenate([starts[1:], [len(seg)]]) if len(seg) else np.zeros(0, int)
        for s, t in zip(starts, ends, strict=True):
            last = np.arange(s + back, t - ahead) if flags is None else np.arange(s + back, t)
            if flags is not None:
                last = last[flags[last]]
            if len(last):
                rows.append(np.stack([np.full(len(last), e), last], axis=1))
    if not rows:
        return np.zeros((0, 2), np.int64)
    return np.concatenate(rows).astype(np.int64)


def window_frames(last_frame: int | np.ndarray, *, steps: int, stride: int) -> np.ndarray:
    """Input frame indices (steps,) of the window ending at ``last_frame``, oldest first."""
    return np.asarray(last_frame)[..., None] - stride * np.arange(steps - 1, -1, -1)


def target_frame(last_frame: int | np.ndarray, *, stride: int, lookahead: int) -> np.ndarray:
    return np.asarray(last_frame) + stride * lookahead


def grouped_order(index: np.ndarray, *, group: int, stride: int, rng: np.random.Generator) -> np.ndarray:
    """A shuffled permutation of ``range(len(index))`` in runs of up to ``group`` neighbours.

    A run holds windows of one episode whose newest frames are ``stride`` apart, so they
    share ``steps - 1`` of their input frames pairwise: a batch made of runs encodes each
    distinct frame once (``XBGNet.forward(frame_index=...)``) instead of once per window.
    Runs are shuffled, so every window is still seen exactly once per epoch.

    Args:
        index: (N, 2) ``(episode, last_frame)`` rows from ``window_index``.
        group: windows per run (1 = a plain shuffle).
        stride: frames between the steps of a window.

    Returns:
        int64 (N,) positions into ``index``.
    """
    if group < 1:
        raise ValueError(f"group must be >= 1, got {group}")
    if group == 1 or len(index) == 0:
        return rng.permutation(len(index)).astype(np.int64)
    episode, last = index[:, 0], index[:, 1]
    # Sorted by (episode, phase, frame): consecutive rows of one (episode, phase) are stride apart
    # unless a gap splits the segment, which only costs sharing, never correctness.
    order = np.lexsort((last, last % stride, episode))
    key = episode[order] * stride + last[order] % stride
    new_key = np.concatenate([[True], key[1:] != key[:-1]])
    run_of_key = np.cumsum(new_key) - 1
    first_of_key = np.flatnonzero(new_key)
    rank_in_key = np.arange(len(order)) - first_of_key[run_of_key]
    bounds = np.concatenate([np.flatnonzero(rank_in_key % group == 0), [len(order)]])
    runs = [order[a:b] for a, b in zip(bounds[:-1], bounds[1:], strict=True)]
    return np.concatenate([runs[i] for i in rng.permutation(len(runs))]).astype(np.int64)
