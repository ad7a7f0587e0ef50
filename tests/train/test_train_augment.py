"""RGB augmentation: shapes/dtypes kept, reproducible under a seed, window mode consistent."""

from __future__ import annotations

import pytest
import torch

from xbg.train.augment import N_TRANSFORMS, AugmentConfig, RgbAugment


def _clip(b: int = 2, t: int = 4, size: int = 32) -> torch.Tensor:
    return torch.rand(b, t, 3, size, size, generator=torch.Generator().manual_seed(3))


@pytest.mark.parametrize("per", ["frame", "window"])
def test_shapes_dtypes_range_and_seed_reproducibility(per: str) -> None:
    aug = RgbAugment(AugmentConfig(enabled=True, p=1.0, per=per), image_size=32)  # type: ignore[arg-type]
    x = _clip()
    a = aug(x, generator=torch.Generator().manual_seed(0))
    b = aug(x, generator=torch.Generator().manual_seed(0))
    c = aug(x, generator=torch.Generator().manual_seed(1))
    assert a.shape == x.shape and a.dtype == x.dtype
    assert float(a.min()) >= 0.0 and float(a.max()) <= 1.0
    assert torch.equal(a, b)
    assert not torch.equal(a, c)


def test_global_rng_is_not_disturbed() -> None:
    aug = RgbAugment(AugmentConfig(enabled=True, p=1.0), image_size=32)
    torch.manual_seed(5)
    expected = torch.rand(3)
    torch.manual_seed(5)
    aug(_clip(), generator=torch.Generator().manual_seed(0))
    assert torch.equal(torch.rand(3), expected)


def test_p_zero_is_identity() -> None:
    aug = RgbAugment(AugmentConfig(enabled=True, p=0.0), image_size=32)
    x = _clip()
    assert torch.equal(aug(x, generator=torch.Generator().manual_seed(0)), x)


@pytest.mark.parametrize("k", range(N_TRANSFORMS))
def test_window_mode_applies_one_draw_to_every_frame(k: int) -> None:
    aug = RgbAugment(AugmentConfig(enabled=True, per="window"), image_size=32)
    frame = torch.rand(1, 1, 3, 32, 32, generator=torch.Generator().manual_seed(k))
    clip = frame.expand(2, 4, 3, 32, 32).contiguous()
    torch.manual_seed(k)
    out = aug.window_augs[k](clip)
    assert out.shape == clip.shape
    # Identical input frames stay identical to each other after the per-window transform.
    assert torch.allclose(out, out[:, :1].expand_as(out), atol=1e-6)


def test_frame_mode_draws_differ_between_frames() -> None:
    aug = RgbAugment(AugmentConfig(enabled=True, per="frame"), image_size=32)
    clip = torch.rand(1, 1, 3, 32, 32).expand(1, 8, 3, 32, 32).contiguous()
    torch.manual_seed(0)
    out = aug.frame_augs[5](clip.flatten(0, 1))  # colour jitter, always applied
    assert not torch.allclose(out[0], out[1])
