"""Depth branch: the authors' reference depth CNN "v3".

Seven 3x3 convolutions (stride 1, padding 1, bias), ReLU after every conv, 2x2 max-pool
after the ReLU of convs 2, 4, 5, 6 and 7 (computed as pool then ReLU: identical), so the map
shrinks by 32:
(N, 1, 224, 224) depth in [0, 1] (4 m clamp) -> (N, 256, 7, 7). 581,600 parameters with
the paper's channels (32, 32, 64, 64, 128, 128, 256).

``stem="unshuffle"`` (the ``small`` preset, not the reference) first folds each 2x2 block of
depth pixels into 4 channels (lossless ``PixelUnshuffle``) and drops the first pool, so the
map shrinks by the same 32 and the output shape is unchanged. The two full-resolution convs
and their ReLU and pool were ~75 % of the branch's training step; at half resolution the
small network's whole training step is 1.6x faster (``benchmarks/depth_stem.py``).
"""

from __future__ import annotations

import torch
from torch import nn

PAPER_DEPTH_CHANNELS = (32, 32, 64, 64, 128, 128, 256)
POOL_AFTER = (1, 3, 4, 5, 6)  # zero-based conv indices followed by a 2x2 max-pool
STEMS = ("pool", "unshuffle")


def pools_after(stem: str) -> tuple[int, ...]:
    """Conv indices followed by a 2x2 max-pool: the unshuffle stem replaces the first pool."""
    if stem not in STEMS:
        raise ValueError(f"depth stem must be one of {STEMS}, got {stem!r}")
    return POOL_AFTER if stem == "pool" else POOL_AFTER[1:]


class DepthCNN(nn.Module):
    """(N, 1, H, W) depth in [0, 1] -> (N, channels[-1], H/32, W/32)."""

    def __init__(self, channels: tuple[int, ...] = PAPER_DEPTH_CHANNELS, *, stem: str = "pool") -> None:
        super().__init__()
        if len(channels) != 7:
            raise ValueError(f"depth CNN needs 7 conv widths, got {channels}")
        pools = pools_after(stem)
        layers: list[nn.Module] = [nn.PixelUnshuffle(2)] if stem == "unshuffle" else []
        c_in = 4 if stem == "unshuffle" else 1
        for i, c_out in enumerate(channels):
            layers.append(nn.Conv2d(c_in, c_out, 3, 1, padding=1))
            # ReLU and max-pool commute exactly (ReLU is monotonic), so the pool runs first and
            # the ReLU, forward and backward, touches a 4x smaller map: the same function and
            # gradients as the reference's conv -> ReLU -> pool, ~10 % less step time on CPU.
            if i in pools:
                layers += [nn.MaxPool2d(2, 2), nn.ReLU(inplace=True)]
            else:
                layers.append(nn.ReLU(inplace=True))
            c_in = c_out
        self.layers = nn.Sequential(*layers)
        self.out_channels = channels[-1]
        # He init: PyTorch's default shrinks the activation variance ~3x per conv, so the
        # branch starts near-silent; measured, its outputs were all zero (dead) after 12
        # epochs of the small preset. The reference's defaults are not part of the paper.
        for module in self.layers:
            if isinstance(module, nn.Conv2d):
                nn.init.kaiming_normal_(module.weight, nonlinearity="relu")
                nn.init.zeros_(module.bias)

    def forward(self, depth: torch.Tensor) -> torch.Tensor:
        return self.layers(depth)
