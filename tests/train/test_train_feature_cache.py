"""Feature cache: computes each (episode, frame) once, returns what the backbone returns, and
round-trips through disk under a key that changes with the backbone weights."""

from __future__ import annotations

from pathlib import Path

import torch

from xbg.model.backbone import BackboneConfig, YoloBackbone
from xbg.train.feature_cache import FeatureCache, cache_key


def _backbone() -> YoloBackbone:
    torch.manual_seed(0)
    return YoloBackbone(BackboneConfig()).eval()


def test_each_frame_is_computed_once_and_values_match() -> None:
    backbone = _backbone()
    cache = FeatureCache()
    rgb = torch.rand(2, 3, 3, 32, 32)
    frames = torch.tensor([[0, 1, 2], [1, 2, 3]])  # frames 1 and 2 shared by both windows
    calls: list[int] = []

    def compute(x: torch.Tensor) -> torch.Tensor:
        calls.append(len(x))
        return backbone(x)

    # Same frame index => same image, as in a real episode.
    rgb[1, 0], rgb[1, 1] = rgb[0, 1], rgb[0, 2]
    out = cache.features(rgb, episode_ids=["a", "a"], frames=frames, compute=compute)
    assert calls == [4] and cache.misses == 4 and cache.hits == 2
    expected = backbone(rgb.flatten(0, 1)).reshape(2, 3, 256, 1, 1)
    assert torch.allclose(out, expected, atol=1e-6)
    cache.features(rgb, episode_ids=["a", "a"], frames=frames, compute=compute)
    assert calls == [4] and cache.hits == 8


def test_disk_round_trip_and_key(tmp_path: Path) -> None:
    backbone = _backbone()
    cache = FeatureCache()
    rgb = torch.rand(1, 2, 3, 32, 32)
    out = cache.features(rgb, episode_ids=["ep"], frames=torch.tensor([[5, 6]]), compute=backbone)
    key = cache_key(backbone, image_size=32, dtype=cache.dtype)
    cache.save(tmp_path, key)
    again = FeatureCache()
    assert again.load(tmp_path, key) == 2
    never = lambda x: (_ for _ in ()).throw(AssertionError("recomputed"))  # noqa: E731
    assert torch.equal(again.features(rgb, episode_ids=["ep"], frames=torch.tensor([[5, 6]]), compute=never), out)
    with torch.no_grad():
        backbone.model[0].conv.weight.add_(1.0)
    assert cache_key(backbone, image_size=32, dtype=cache.dtype) != key
    assert FeatureCache().load(tmp_path, "missing") == 0
