"""Per-frame cache of frozen-backbone RGB features, keyed by (episode id, frame index).

A frame is the input of up to 16 windows x 3 phases, so with a fixed backbone (frozen, BN in
eval mode) and no augmentation its 256 x 7 x 7 map is the same every time: compute it once
and reuse it. Valid only under those conditions (``TrainConfig.uses_feature_cache``); the
loop never uses it otherwise. Memory: 50 KB a frame in float32 at 224 px (9 GB per 100 min
of 30 Hz data; ``cache_dtype="bfloat16"`` halves it at the cost of rounding).
"""

from __future__ import annotations

from collections.abc import Callable

import torch


class FeatureCache:
    """In-memory map (episode id, frame) -> (C, h, w) feature tensor on ``device``."""

    def __init__(self, *, dtype: torch.dtype = torch.float32, device: torch.device | str = "cpu") -> None:
        self.dtype = dtype
        self.device = torch.device(device)
        self._store: dict[tuple[str, int], torch.Tensor] = {}
        self.hits = 0
        self.misses = 0

    def __len__(self) -> int:
        return len(self._store)

    def features(
        self,
        rgb: torch.Tensor,
        *,
        episode_ids: list[str],
        frames: torch.Tensor,
        compute: Callable[[torch.Tensor], torch.Tensor],
    ) -> torch.Tensor:
        """Features of every frame of a batch, computing only the frames not seen before.

        Args:
            rgb: (B, T, 3, H, W) model-ready RGB (float, [0, 1], at the model's size).
            episode_ids: the B windows' episode ids.
            frames: (B, T) int64 frame indices.
            compute: the backbone, (N, 3, H, W) -> (N, C, h, w), called once on the new frames.

        Returns:
            (B, T, C, h, w) in ``self.dtype``.
        """
        b, t = frames.shape
        keys = [(episode_ids[i], int(f)) for i in range(b) for f in frames[i].tolist()]
        missing: dict[tuple[str, int], int] = {}
        for n, key in enumerate(keys):
            if key not in self._store and key not in missing:
                missing[key] = n
        if missing:
            flat = rgb.reshape(b * t, *rgb.shape[2:])
            with torch.no_grad():
                new = compute(flat[list(missing.values())])
            for key, feat in zip(missing, new, strict=True):
                self._store[key] = feat.detach().to(self.device, self.dtype)
        self.misses += len(missing)
        self.hits += len(keys) - len(missing)
        stacked = torch.stack([self._store[key] for key in keys])
        return stacked.reshape(b, t, *stacked.shape[1:])
