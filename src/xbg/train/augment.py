"""RGB augmentation of the reference, batched on the training device with kornia.

With probability ``p`` (0.3) a frame gets one of nine transforms chosen uniformly, as in the
authors' reference code; the transform's own probability and parameters are then drawn as in
torchvision. ``per="frame"`` draws independently for every frame, as the reference did;
``per="window"`` draws once per window and applies the same transform and parameters to all
its frames (temporally consistent). Depth is never augmented.

Differences from torchvision, all small: RandomZoomOut(side_range 1-1.05, fill 1) + resize
is an affine zoom-out by 1/1.05..1 with a random shift up to 2.4 %; ElasticTransform's
alpha 50 / sigma 5 px at the reference's 224 px (``TIMING.image_size``) become kornia's
normalised alpha 50/224 and sigma scaled with the image size. White fill (``fill=1``) is
exact: geometric transforms run on the inverted image with zero padding.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import torch
from torch import nn

from xbg.spec.timing import TIMING

N_TRANSFORMS = 9
TRANSFORM_NAMES = (
    "erasing", "zoom_out", "rotation", "elastic", "equalize",
    "color_jitter", "gaussian_blur", "posterize", "autocontrast",
)  # fmt: skip


@dataclass(frozen=True, kw_only=True)
class AugmentConfig:
    """``p``: probability that a frame (or window) is augmented; ``per``: "frame" or "window"."""

    enabled: bool = False
    p: float = 0.3
    per: Literal["frame", "window"] = "frame"

    def __post_init__(self) -> None:
        if self.per not in ("frame", "window"):
            raise ValueError(f"augment per must be 'frame' or 'window', got {self.per!r}")
        if not 0.0 <= self.p <= 1.0:
            raise ValueError(f"augment p must be in [0, 1], got {self.p}")


class WhiteFill(nn.Module):
    """Run a zero-padding geometric transform so that uncovered pixels become 1 (white)."""

    def __init__(self, aug: nn.Module) -> None:
        super().__init__()
        self.aug = aug

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return 1.0 - self.aug(1.0 - x)


def _odd(x: float) -> int:
    k = int(x)
    return k if k % 2 else k + 1


def _transforms(image_size: int) -> list[Callable[[], nn.Module]]:
    """Factories of the nine reference transforms, each for (N, 3, H, W) float in [0, 1]."""
    import kornia.augmentation as K

    reference_px = TIMING.image_size  # the reference's image size, at which its parameters are given
    sigma_px = 5.0 * image_size / reference_px
    shift = (1 - 1 / 1.05) / 2
    return [
        lambda: K.RandomErasing(scale=(0.01, 0.02), value=1.0, p=0.3),
        lambda: WhiteFill(K.RandomAffine(degrees=0.0, scale=(1 / 1.05, 1.0), translate=(shift, shift), p=0.3)),
        lambda: WhiteFill(K.RandomAffine(degrees=4.0, p=1.0)),
        lambda: WhiteFill(K.RandomElasticTransform(
            kernel_size=(_odd(8 * sigma_px + 1),) * 2, sigma=(sigma_px, sigma_px),
            alpha=(50 / reference_px, 50 / reference_px), p=1.0)),
        lambda: K.RandomEqualize(p=0.5),
        lambda: K.ColorJitter(brightness=0.5, hue=0.3, p=1.0),
        lambda: K.RandomGaussianBlur(kernel_size=(9, 5), sigma=(0.1, 5.0), p=1.0),  # tv (w=5, h=9)
        lambda: K.RandomPosterize(bits=(4.0, 4.0), p=0.5),
        lambda: K.RandomAutoContrast(p=0.5),
    ]  # fmt: skip


def _per_clip(aug: nn.Module) -> nn.Module:
    """The same transform on (B, T, C, H, W) clips, one parameter draw per clip."""
    import kornia.augmentation as K

    if isinstance(aug, WhiteFill):
        return WhiteFill(K.VideoSequential(aug.aug, data_format="BTCHW", same_on_frame=True))
    return K.VideoSequential(aug, data_format="BTCHW", same_on_frame=True)


class RgbAugment(nn.Module):
    """(B, T, 3, H, W) float RGB in [0, 1] -> same shape and dtype, augmented.

    Randomness comes only from ``generator`` (its draws seed kornia inside a forked RNG),
    so a run is reproducible under a seed and does not disturb the global RNG.
    """

    def __init__(self, config: AugmentConfig, *, image_size: int) -> None:
        super().__init__()
        self.config = config
        factories = _transforms(image_size)
        self.frame_augs = nn.ModuleList(f() for f in factories)
        # Window mode: one parameter draw per clip, shared by its T frames.
        self.window_augs = nn.ModuleList(_per_clip(f()) for f in factories)

    def forward(self, rgb: torch.Tensor, *, generator: torch.Generator) -> torch.Tensor:
        b, t = rgb.shape[:2]
        per_frame = self.config.per == "frame"
        units = b * t if per_frame else b
        apply = torch.rand(units, generator=generator) < self.config.p
        choice = torch.randint(N_TRANSFORMS, (units,), generator=generator)
        seed = int(torch.randint(2**62, (1,), generator=generator))
        out = rgb.clone()
        flat = out.view(b * t, *rgb.shape[2:]) if per_frame else out
        augs = self.frame_augs if per_frame else self.window_augs
        devices = [rgb.device] if rgb.device.type == "cuda" else []
        with torch.random.fork_rng(devices=devices):
            torch.manual_seed(seed)
            for k in range(N_TRANSFORMS):
                idx = torch.nonzero(apply & (choice == k)).flatten().to(rgb.device)
                if len(idx) == 0:
                    continue
                flat[idx] = augs[k](flat[idx].float()).clamp_(0.0, 1.0).to(rgb.dtype)
        return out
