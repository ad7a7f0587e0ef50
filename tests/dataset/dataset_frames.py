"""Deterministic frames for dataset tests."""

from __future__ import annotations

import numpy as np


def frames(n: int, size: int = 16, t0: float = 0.0) -> dict[str, np.ndarray]:
    """n frames of deterministic content: rgb red channel = frame index, depth = 100 * index."""
    k = np.arange(n)
    rgb = np.zeros((n, size, size, 3), np.uint8)
    rgb[..., 0] = (k % 256)[:, None, None]
    rgb[..., 2] = 200
    return {
        "timestamp_s": t0 + k / 30.0,
        "rgb": rgb,
        "depth_mm": np.broadcast_to((100 * k).astype(np.uint16)[:, None, None], (n, size, size)).copy(),
        "joint_pos_rad": np.tile(np.linspace(-0.1, 0.1, 21), (n, 1)) + 0.001 * k[:, None],
        "motor_current": np.sin(k[:, None] + np.arange(8)),
        "walk_goal": np.zeros((n, 3)),
    }
