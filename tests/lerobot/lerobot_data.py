"""Tiny episodes for the LeRobot tests (named apart from conftest: several test folders have one)."""

from __future__ import annotations

import numpy as np

SIZE = 32
LENGTHS = {"ep-a": 40, "ep-b": 25, "ep-c": 33}


def episode_frames(n: int, seed: int) -> dict[str, np.ndarray]:
    """Smooth moving images (what a video codec meets), depth with no-data holes, behaviour
    changes and an unlabelled stretch, a camera gap that starts a new segment."""
    rng = np.random.default_rng(seed)
    k = np.arange(n)[:, None, None]
    y, x = np.mgrid[0:SIZE, 0:SIZE][:, None]
    shape = (n, SIZE, SIZE)
    rgb = np.stack([np.broadcast_to(c, shape) for c in ((x * 6 + k * 3) % 256, (y * 5 + 40) % 256, 90 + seed * 20 + 0 * x)],
                   axis=-1).astype(np.uint8)  # fmt: skip
    depth = (800 + 40 * x + 10 * y + 5 * k).astype(np.uint16)
    depth[:, :4, :4] = 0
    behaviour = np.full(n, seed % 3, np.int16)
    behaviour[n // 2 :] = 3
    behaviour[-3:] = -1
    t = np.arange(n) / 30.0 + 100.0 * seed
    t[n // 3 :] += 0.5  # a gap
    segment = (np.arange(n) >= n // 3).astype(np.int32)
    return {
        "timestamp_s": t, "rgb": rgb, "depth_mm": depth,
        "joint_pos_rad": rng.normal(0, 0.3, (n, 21)).astype(np.float32),
        "motor_current": rng.normal(0, 5, (n, 8)).astype(np.float32),
        "walk_goal": np.clip(rng.normal(0, 0.5, (n, 3)), -1, 1).astype(np.float32),
        "behaviour_id": behaviour, "segment": segment,
    }  # fmt: skip


