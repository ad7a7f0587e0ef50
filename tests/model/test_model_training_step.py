"""Gradient-level properties: the frozen backbone stays fixed; a tiny model overfits one batch."""

from __future__ import annotations

import torch
import torch.nn.functional as F

from xbg.model.backbone import BackboneConfig
from xbg.model.config import ModelConfig
from xbg.model.xbg_net import XBGNet


def _tiny(**changes: object) -> ModelConfig:
    return ModelConfig(preset="custom", image_size=64, hidden=32, depth_channels=(4, 4, 8, 8, 8, 8, 16), **changes)  # type: ignore[arg-type]


def _batch(b: int = 4, t: int = 3) -> tuple[torch.Tensor, ...]:
    g = torch.Generator().manual_seed(0)
    return (torch.rand(b, t, 3, 64, 64, generator=g), torch.rand(b, t, 1, 64, 64, generator=g),
            torch.randn(b, t, 32, generator=g), torch.randn(b, 24, generator=g))


def test_frozen_backbone_gets_no_gradient_and_does_not_change() -> None:
    torch.manual_seed(0)
    model = XBGNet(_tiny()).train()
    assert model.backbone is not None and not model.backbone.training
    before = {k: v.clone() for k, v in model.backbone.state_dict().items()}
    optimizer = torch.optim.Adam([p for p in model.parameters() if p.requires_grad], lr=1e-2)
    rgb, depth, state, target = _batch()
    F.mse_loss(model(rgb, depth, state).last, target).backward()
    optimizer.step()
    assert all(p.grad is None for p in model.backbone.parameters())
    assert model.fusion.weight.grad is not None
    # Weights and BatchNorm running statistics are bitwise unchanged.
    assert all(torch.equal(before[k], v) for k, v in model.backbone.state_dict().items())


def test_trainable_backbone_does_learn() -> None:
    torch.manual_seed(0)
    model = XBGNet(_tiny(backbone=BackboneConfig(trainable=True))).train()
    assert model.backbone is not None
    before = model.backbone.model[0].conv.weight.clone()
    optimizer = torch.optim.Adam(model.parameters(), lr=1e-2)
    rgb, depth, state, target = _batch()
    F.mse_loss(model(rgb, depth, state).last, target).backward()
    optimizer.step()
    assert not torch.equal(before, model.backbone.model[0].conv.weight)


def test_tiny_model_overfits_one_batch() -> None:
    torch.manual_seed(0)
    config = ModelConfig(preset="custom", image_size=32, hidden=32, depth_channels=(4, 4, 8, 8, 8, 8, 16), drop_rate=0.0)
    model = XBGNet(config).train()
    optimizer = torch.optim.Adam([p for p in model.parameters() if p.requires_grad], lr=3e-3)
    g = torch.Generator().manual_seed(0)
    rgb, depth = torch.rand(4, 2, 3, 32, 32, generator=g), torch.rand(4, 2, 1, 32, 32, generator=g)
    state, target = torch.randn(4, 2, 32, generator=g), torch.randn(4, 24, generator=g)
    losses = []
    for _ in range(100):
        loss = F.mse_loss(model(rgb, depth, state).last, target)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        losses.append(loss.item())
    assert losses[-1] < losses[0] / 10, (losses[0], losses[-1])
