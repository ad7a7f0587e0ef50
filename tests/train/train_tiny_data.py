"""A tiny generated episode dataset and config for training tests (a few hundred KB)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from xbg.dataset.writer import EpisodeWriter, create_dataset
from xbg.model.config import ModelConfig
from xbg.spec.robot import ERGOCUB
from xbg.train.config import TrainConfig
from xbg.windows.dataset import WindowConfig


def make_dataset(root: Path, *, n_episodes: int = 3, n_frames: int = 40, size: int = 32, failed: tuple[int, ...] = (),
                 depth_models: tuple[str | None, ...] = ()) -> Path:
    """Episodes whose images and joints move together, so there is something to learn;
    those numbered in ``failed`` are recorded as failed simulator demonstrations. With
    ``depth_models``, episode e records the simulator's depth model ``depth_models[e]`` (None:
    a real-robot episode, no simulator record)."""
    create_dataset(root, ERGOCUB, image_size=size)
    rng = np.random.default_rng(0)
    yy, xx = np.mgrid[0:size, 0:size]
    for e in range(n_episodes):
        k = np.arange(n_frames)
        phase = 0.2 * k + e
        cx = (size / 2 + size / 4 * np.sin(phase))[:, None, None]
        blob = np.exp(-((xx[None] - cx) ** 2 + (yy[None] - size / 2) ** 2) / (size / 4) ** 2)
        rgb = np.stack([255 * blob, 128 * (1 - blob), np.full_like(blob, 60.0)], -1).astype(np.uint8)
        depth = (1000 + 2000 * blob).astype(np.uint16)
        joints = 0.3 * np.sin(phase[:, None] + np.linspace(0, 3, 21)) + 0.01 * rng.standard_normal((n_frames, 21))
        meta: dict[str, object] = {"behaviour": "handwave", "expert": {"success": e not in failed}}
        if depth_models and depth_models[e] is not None:
            meta["simulator"] = {"depth_model": depth_models[e]}
        with EpisodeWriter(root, f"ep{e}", spec=ERGOCUB, meta=meta) as writer:
            writer.append_many({
                "timestamp_s": k / 30.0,
                "rgb": rgb,
                "depth_mm": depth,
                "joint_pos_rad": joints.astype(np.float32),
                "motor_current": np.cos(phase[:, None] + np.arange(8)).astype(np.float32),
                "walk_goal": np.stack([np.sin(phase), np.cos(phase), 0 * phase], 1).astype(np.float32),
                "behaviour_id": np.zeros(n_frames, np.int16),
                "segment": np.zeros(n_frames, np.int32),
            })  # fmt: skip
    return root


def tiny_config(dataset: Path, out: Path, **changes: object) -> TrainConfig:
    """A CPU-cheap config: 64 px model on a 32 px dataset (exercises the resize), 4-step windows."""
    model = ModelConfig(preset="custom", image_size=64, hidden=32, depth_channels=(4, 4, 8, 8, 8, 8, 16))
    config = TrainConfig(
        dataset=str(dataset), out=str(out), model=model,
        window=WindowConfig(steps=4, stride=1, lookahead_steps=2),
        epochs=1, batch_size=8, val_fraction=0.34, precision="fp32", progress=False, tensorboard=False,
    )  # fmt: skip
    return config.replace(**changes)
