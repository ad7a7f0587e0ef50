"""Per-frame cache of frozen-backbone RGB features, keyed by (episode id, frame index).

A frame is the input of up to 16 windows x 3 phases, so with a fixed backbone (frozen, BN in
eval mode) and no augmentation its 256 x 7 x 7 map is the same every time: compute it once
and reuse it. Valid only under those conditions (``TrainConfig.uses_feature_cache``); the
loop never uses it otherwise. Memory: 50 KB a frame in float32 at 224 px (9 GB per 100 min
of 30 Hz data; ``cache_dtype="bfloat16"`` halves it at the cost of rounding).

On disk (optional): ``save``/``load`` keep the cache in ``DIR/<key>/features.safetensors``
(with a manifest), where ``key`` digests the backbone weights, the image size and the dtype,
so later runs (other variants, seeds) on the same frames skip the backbone entirely and a
changed backbone never reuses stale features.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from pathlib import Path

import torch

from xbg.model.checkpoint import read_verified_tensors, tensors_to_bytes
from xbg.model.manifest import verify_manifest, write_dir_atomic
from xbg.spec.errors import CheckpointError

CACHE_FILE = "features.safetensors"


def cache_key(backbone: torch.nn.Module, *, image_size: int, dtype: torch.dtype) -> str:
    """Digest of everything the cached features depend on."""
    digest = hashlib.sha256(tensors_to_bytes(backbone.state_dict()))
    digest.update(f"{image_size}|{dtype}|{type(backbone).__name__}".encode())
    return digest.hexdigest()[:16]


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

    def save(self, directory: Path, key: str) -> Path:
        """Write every cached feature to ``directory/key`` atomically (manifest included)."""
        tensors: dict[str, torch.Tensor] = {}
        for episode in sorted({e for e, _ in self._store}):
            frames = sorted(f for e, f in self._store if e == episode)
            tensors[f"{episode}/frames"] = torch.tensor(frames, dtype=torch.int64)
            tensors[f"{episode}/features"] = torch.stack([self._store[(episode, f)] for f in frames]).cpu()
        return write_dir_atomic(Path(directory) / key, {CACHE_FILE: tensors_to_bytes(tensors)})

    def load(self, directory: Path, key: str) -> int:
        """Add the features saved under ``directory/key``; returns how many frames were loaded.

        A missing directory loads nothing; a corrupted one raises ``CheckpointError``.
        """
        root = Path(directory) / key
        if not root.exists():
            return 0
        verify_manifest(root, required=(CACHE_FILE,))
        tensors = read_verified_tensors(root, CACHE_FILE)
        n = 0
        for name, frames in tensors.items():
            if not name.endswith("/frames"):
                continue
            episode = name[: -len("/frames")]
            features = tensors.get(f"{episode}/features")
            if features is None or len(features) != len(frames):
                raise CheckpointError(f"{root / CACHE_FILE}: episode {episode!r} has mismatched frames/features")
            for f, feat in zip(frames.tolist(), features, strict=True):
                self._store[(episode, int(f))] = feat.to(self.device, self.dtype)
                n += 1
        return n
