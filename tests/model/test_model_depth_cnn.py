"""Depth CNN v3: parameter count, output shape, and exact equality with the reference order
conv -> ReLU -> pool (the module pools before the ReLU, which commutes)."""

from __future__ import annotations

import torch
from torch import nn

from xbg.model.depth_cnn import POOL_AFTER, DepthCNN


def _reference_order(model: DepthCNN) -> nn.Sequential:
    layers: list[nn.Module] = []
    convs = [m for m in model.layers if isinstance(m, nn.Conv2d)]
    for i, conv in enumerate(convs):
        layers += [conv, nn.ReLU()]
        if i in POOL_AFTER:
            layers.append(nn.MaxPool2d(2, 2))
    return nn.Sequential(*layers)


def test_parameter_count_and_shape() -> None:
    model = DepthCNN()
    assert sum(p.numel() for p in model.parameters()) == 581_600
    with torch.no_grad():
        assert model(torch.rand(1, 1, 224, 224)).shape == (1, 256, 7, 7)


def test_same_outputs_and_gradients_as_conv_relu_pool() -> None:
    torch.manual_seed(0)
    model = DepthCNN((4, 4, 8, 8, 8, 8, 16))
    reference = _reference_order(model)
    x = torch.rand(2, 1, 64, 64)
    out = model(x)
    out_ref = reference(x)
    assert torch.equal(out, out_ref)
    g = torch.randn_like(out)
    grads = torch.autograd.grad(out, list(model.parameters()), g)
    grads_ref = torch.autograd.grad(out_ref, list(model.parameters()), g)
    assert all(torch.equal(a, b) for a, b in zip(grads, grads_ref, strict=True))


def test_fresh_depth_cnn_output_varies_with_its_input() -> None:
    # He init keeps the signal through 7 ReLU convs (PyTorch's default shrinks it ~3x a layer).
    torch.manual_seed(0)
    out = DepthCNN((8, 8, 16, 16, 32, 32, 64))(torch.rand(16, 1, 96, 96))
    assert out.std(0).mean().item() > 0.05 and (out > 0).float().mean().item() > 0.2


def test_unshuffle_stem_keeps_the_output_shape_and_replaces_the_first_pool() -> None:
    torch.manual_seed(0)
    channels = (8, 8, 16, 16, 32, 32, 64)
    pool, unshuffle = DepthCNN(channels), DepthCNN(channels, stem="unshuffle")
    x = torch.rand(2, 1, 96, 96)
    assert pool(x).shape == unshuffle(x).shape == (2, 64, 3, 3)
    assert isinstance(unshuffle.layers[0], nn.PixelUnshuffle)
    convs = [m for m in unshuffle.layers if isinstance(m, nn.Conv2d)]
    assert convs[0].in_channels == 4
    assert sum(isinstance(m, nn.MaxPool2d) for m in unshuffle.layers) == len(POOL_AFTER) - 1
    # Lossless fold: every input pixel reaches the first conv's output.
    x.requires_grad_(True)
    convs[0](unshuffle.layers[0](x)).sum().backward()
    assert x.grad is not None and bool((x.grad != 0).all())


def test_unknown_stem_is_refused_and_old_configs_keep_the_reference_stem() -> None:
    import pytest

    from xbg.model.config import ModelConfig

    with pytest.raises(ValueError, match="stem"):
        DepthCNN(stem="stride")
    with pytest.raises(ValueError, match="stem"):
        ModelConfig(depth_stem="stride")
    old = ModelConfig().to_json()
    del old["depth_stem"]  # a checkpoint written before the option existed
    assert ModelConfig.from_json(old).depth_stem == "pool"
