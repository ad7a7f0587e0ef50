"""Layer table of an ``XBGNet``: output shapes, trainable/frozen parameters, FLOPs per frame.

FLOPs are counted analytically (2 per multiply-accumulate) from forward hooks on Conv2d,
Linear and LSTM modules, for one frame (B = T = 1): per-frame encoder plus one LSTM step and
the head. The runtime re-runs the LSTM over T steps per window; ``temporal_flops_per_window``
gives that part separately.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import nn

from xbg.model.xbg_net import XBGNet, count_parameters


@dataclass(frozen=True, kw_only=True)
class LayerRow:
    name: str
    kind: str
    out_shape: tuple[int, ...]
    trainable: int
    frozen: int
    flops: int


def _module_flops(module: nn.Module, inputs: tuple[torch.Tensor, ...], output: object) -> int:
    if isinstance(module, nn.Conv2d) and isinstance(output, torch.Tensor):
        k = module.in_channels // module.groups * math.prod(module.kernel_size)
        return 2 * output.numel() * k
    if isinstance(module, nn.Linear) and isinstance(output, torch.Tensor):
        return 2 * (output.numel() // module.out_features) * module.in_features * module.out_features
    if isinstance(module, nn.LSTM):
        steps = inputs[0].shape[0] * inputs[0].shape[1]
        return 2 * 4 * module.hidden_size * (module.input_size + module.hidden_size) * steps
    return 0


def _rows(model: XBGNet) -> list[tuple[str, nn.Module]]:
    rows: list[tuple[str, nn.Module]] = []
    if model.backbone is not None:
        rows += [(f"backbone.model.{i}", m) for i, m in enumerate(model.backbone.model)]
    if model.depth_cnn is not None:
        rows += [
            (f"depth_cnn.layers.{i}", m)
            for i, m in enumerate(model.depth_cnn.layers)
            if isinstance(m, nn.Conv2d | nn.MaxPool2d)
        ]
    rows += [("fusion", model.fusion), ("proprio", model.proprio), ("lstm", model.lstm), ("head", model.head)]
    if model.behaviour_head is not None:
        rows.append(("behaviour_head", model.behaviour_head))
    return rows


def layer_table(model: XBGNet) -> list[LayerRow]:
    """One row per block, measured with one frame through ``model`` in eval mode."""
    cfg = model.config
    rows = _rows(model)
    shapes: dict[str, tuple[int, ...]] = {}
    flops: dict[str, int] = {name: 0 for name, _ in rows}
    handles = []
    for name, module in rows:
        def shape_hook(_m: nn.Module, _i: object, out: object, name: str = name) -> None:
            tensor = out[0] if isinstance(out, tuple) else out
            assert isinstance(tensor, torch.Tensor)
            shapes[name] = tuple(tensor.shape[1:])

        handles.append(module.register_forward_hook(shape_hook))
        for leaf in module.modules():
            def flop_hook(m: nn.Module, i: tuple[torch.Tensor, ...], out: object, name: str = name) -> None:
                flops[name] += _module_flops(m, i, out)

            handles.append(leaf.register_forward_hook(flop_hook))
    was_training = model.training
    model.eval()
    s = cfg.image_size
    try:
        with torch.no_grad():
            model(torch.rand(1, 1, 3, s, s), torch.rand(1, 1, 1, s, s), torch.zeros(1, 1, cfg.state_dim))
    finally:
        for h in handles:
            h.remove()
        model.train(was_training)
    table = []
    for name, module in rows:
        trainable, frozen = count_parameters(module)
        table.append(LayerRow(name=name, kind=type(module).__name__, out_shape=shapes[name],
                              trainable=trainable, frozen=frozen, flops=flops[name]))
    return table


def temporal_flops_per_window(model: XBGNet, steps: int = 16) -> int:
    """LSTM FLOPs over a ``steps``-long window plus one head evaluation."""
    lstm = model.lstm
    total = 2 * 4 * lstm.hidden_size * (lstm.input_size + lstm.hidden_size) * steps
    return total + sum(2 * m.in_features * m.out_features for m in model.head if isinstance(m, nn.Linear))


def format_table(model: XBGNet) -> str:
    """The table as text, with totals."""
    table = layer_table(model)
    lines = [f"XBGNet variant={model.config.variant} preset={model.config.preset} "
             f"image={model.config.image_size}px hidden={model.config.hidden}"]
    if model.config.preset != "paper":
        lines.append("NOTE: not the paper's network (a reduced preset for quick CPU runs)")
    lines.append(f"{'layer':<22} {'type':<12} {'output (per frame)':<20} {'trainable':>11} {'frozen':>10} {'MFLOPs':>10}")
    for r in table:
        shape = "x".join(str(d) for d in r.out_shape)
        lines.append(f"{r.name:<22} {r.kind:<12} {shape:<20} {r.trainable:>11,} {r.frozen:>10,} {r.flops / 1e6:>10.1f}")
    trainable, frozen = count_parameters(model)
    total_flops = sum(r.flops for r in table)
    lines.append(f"{'total':<22} {'':<12} {'':<20} {trainable:>11,} {frozen:>10,} {total_flops / 1e6:>10.1f}")
    lines.append(f"GFLOPs per frame (encoder + 1 LSTM step + head): {total_flops / 1e9:.3f}; "
                 f"LSTM + head over a 16-step window: {temporal_flops_per_window(model) / 1e6:.1f} MFLOPs")
    return "\n".join(lines)
