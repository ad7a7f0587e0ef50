"""A PNG grid of augmented frames, to check the augmentation by eye."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import torch

from xbg.dataset.atomic import write_bytes_atomic
from xbg.dataset.reader import Dataset
from xbg.train.augment import AugmentConfig, RgbAugment


def augment_grid(rgb_u8: np.ndarray, *, config: AugmentConfig, rows: int, seed: int) -> np.ndarray:
    """Row 0: the frames (N, H, W, 3) uint8 as stored; rows 1..rows: independent augmented draws.

    Returns the grid as uint8 (rows + 1) * H x N * W x 3. In window mode the N frames are
    one window, so each row shows one draw applied to all of them.
    """
    n, h, w, _ = rgb_u8.shape
    x = torch.from_numpy(rgb_u8).permute(0, 3, 1, 2).float().div(255.0)[None]  # (1, N, 3, H, W)
    aug = RgbAugment(config, image_size=h)
    generator = torch.Generator().manual_seed(seed)
    out = [x[0]]
    for _ in range(rows):
        out.append(aug(x, generator=generator)[0])
    grid = torch.stack(out)  # (rows + 1, N, 3, H, W)
    grid = grid.permute(0, 3, 1, 4, 2).reshape((rows + 1) * h, n * w, 3)
    return (grid.clamp(0, 1) * 255).round().to(torch.uint8).numpy()


def write_preview(dataset_dir: Path, out_png: Path, *, n_frames: int, rows: int, config: AugmentConfig, seed: int) -> Path:
    """Augment ``n_frames`` frames spread over the first episode and write the grid as PNG."""
    from PIL import Image

    dataset = Dataset(Path(dataset_dir))
    episode = dataset.episodes[0]
    frames = np.linspace(0, episode.n_frames - 1, n_frames).round().astype(int)
    rgb = np.stack([np.asarray(episode["rgb"][int(k)]) for k in frames])
    grid = augment_grid(rgb, config=config, rows=rows, seed=seed)
    buffer = io.BytesIO()
    Image.fromarray(grid).save(buffer, format="PNG")
    write_bytes_atomic(Path(out_png), buffer.getvalue())
    return Path(out_png)
