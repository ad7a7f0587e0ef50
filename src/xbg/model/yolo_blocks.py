"""YOLOv8 building blocks, written natively so their state_dict keys match ultralytics.

Attribute names (``conv``, ``bn``, ``cv1``, ``cv2``, ``m``) are those of ultralytics'
``ultralytics.nn.modules``, so the released COCO weights of layers 0-9 of
``DetectionModel('yolov8n.yaml')`` load with ``strict=True``.
"""

from __future__ import annotations

import torch
from torch import nn

BN_EPS = 1e-3
BN_MOMENTUM = 0.03


class Conv(nn.Module):
    """Conv2d (no bias, padding k//2) -> BatchNorm2d(eps 1e-3, momentum 0.03) -> SiLU (optional)."""

    def __init__(self, c_in: int, c_out: int, k: int = 1, s: int = 1, *, act: bool = True) -> None:
        super().__init__()
        self.conv = nn.Conv2d(c_in, c_out, k, s, padding=k // 2, bias=False)
        self.bn = nn.BatchNorm2d(c_out, eps=BN_EPS, momentum=BN_MOMENTUM)
        self.act: nn.Module = nn.SiLU() if act else nn.Identity()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.act(self.bn(self.conv(x)))


class Bottleneck(nn.Module):
    """Two 3x3 Convs with an optional residual add (channels unchanged)."""

    def __init__(self, c: int, *, shortcut: bool = True) -> None:
        super().__init__()
        self.cv1 = Conv(c, c, 3)
        self.cv2 = Conv(c, c, 3)
        self.add = shortcut

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = self.cv2(self.cv1(x))
        return x + y if self.add else y


class C2f(nn.Module):
    """CSP block with 2 convs: split, chain ``n`` bottlenecks on one half, concat all, 1x1 conv."""

    def __init__(self, c_in: int, c_out: int, n: int = 1, *, shortcut: bool = True) -> None:
        super().__init__()
        self.c = c_out // 2
        self.cv1 = Conv(c_in, 2 * self.c, 1)
        self.cv2 = Conv((2 + n) * self.c, c_out, 1)
        self.m = nn.ModuleList(Bottleneck(self.c, shortcut=shortcut) for _ in range(n))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        ys = list(self.cv1(x).chunk(2, dim=1))
        for block in self.m:
            ys.append(block(ys[-1]))
        return self.cv2(torch.cat(ys, dim=1))


class SPPF(nn.Module):
    """Spatial pyramid pooling (fast): 1x1 conv, three chained 5x5 max-pools, concat, 1x1 conv.

    ``cv1_act=True`` matches the released ``yolov8n.pt`` (ultralytics <= 8.3); ultralytics
    >= 8.4 builds it with ``act=False``.
    """

    def __init__(self, c_in: int, c_out: int, k: int = 5, *, cv1_act: bool = True) -> None:
        super().__init__()
        c_hidden = c_in // 2
        self.cv1 = Conv(c_in, c_hidden, 1, act=cv1_act)
        self.cv2 = Conv(4 * c_hidden, c_out, 1)
        self.m = nn.MaxPool2d(kernel_size=k, stride=1, padding=k // 2)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        ys = [self.cv1(x)]
        for _ in range(3):
            ys.append(self.m(ys[-1]))
        return self.cv2(torch.cat(ys, dim=1))
