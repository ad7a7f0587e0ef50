"""``meta/stats.json`` entries: min, max, mean, std, count and five quantiles per feature.

LeRobot's layout: a vector feature has one value per dimension (shape ``[D]``, ``[1]`` for a
scalar column); a camera one per channel (shape ``(C, 1, 1)``), RGB divided by 255, depth in
its stored unit; ``count`` is the number of frames counted. Cameras count the frames LeRobot
samples (``export.image_sample``), vectors every frame. Unlike LeRobot, which estimates
quantiles from 5000-bin histograms, these are exact over what they count: vectors with
``np.quantile``, images from per-value histograms (their values are integers), so the
statistics of many episodes are their histograms summed.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from xbg.lerobot.layout import QUANTILES


def vector_stats(values: np.ndarray) -> dict[str, list[Any]]:
    """Stats of ``values`` (T,) or (T, D) over frames, population std (ddof 0)."""
    x = np.asarray(values, np.float64).reshape(len(values), -1)
    stats: dict[str, list[Any]] = {
        "min": x.min(axis=0).tolist(), "max": x.max(axis=0).tolist(),
        "mean": x.mean(axis=0).tolist(), "std": x.std(axis=0).tolist(), "count": [len(x)],
    }  # fmt: skip
    for name, q in QUANTILES.items():
        stats[name] = np.quantile(x, q, axis=0).tolist()
    return stats


def value_histogram(images: np.ndarray, n_values: int) -> np.ndarray:
    """(C, n_values) counts of each integer value per channel of ``images`` (T, H, W[, C])."""
    x = np.asarray(images)
    x = x.reshape(-1, x.shape[-1] if x.ndim == 4 else 1)
    return np.stack([np.bincount(x[:, c], minlength=n_values) for c in range(x.shape[1])])


def histogram_stats(hist: np.ndarray, *, n_frames: int, scale: float) -> dict[str, list[Any]]:
    """Stats per channel of the values ``v * scale`` counted in ``hist`` (C, V), shape (C, 1, 1),
    the quantiles interpolated between order statistics as ``np.quantile``'s default does."""
    values = np.arange(hist.shape[1], dtype=np.float64) * scale
    per_channel: dict[str, list[float]] = {name: [] for name in ("min", "max", "mean", "std", *QUANTILES)}
    for counts in hist.astype(np.int64):
        total = int(counts.sum())
        present = np.flatnonzero(counts)
        mean = float(counts @ values) / total
        cumulative = np.cumsum(counts)
        per_channel["min"].append(float(values[present[0]]))
        per_channel["max"].append(float(values[present[-1]]))
        per_channel["mean"].append(mean)
        per_channel["std"].append(float(np.sqrt(counts @ (values - mean) ** 2 / total)))
        for name, q in QUANTILES.items():
            position = q * (total - 1)
            below = int(np.floor(position))
            # the k-th smallest value (0-based) is the first whose cumulative count exceeds k
            lo, hi = values[np.searchsorted(cumulative, [below, min(below + 1, total - 1)], side="right")]
            per_channel[name].append(float(lo + (position - below) * (hi - lo)))
    stats: dict[str, list[Any]] = {name: [[[v]] for v in vals] for name, vals in per_channel.items()}
    stats["count"] = [n_frames]
    return stats
