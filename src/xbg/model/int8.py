"""The depth CNN in int8 for the CPU tick: post-training static quantisation.

The depth branch is most of the paper network's CPU tick (two 32-channel convolutions at
224^2). PyTorch's FX quantisation flow (x86 engine: fbgemm's int8 kernels) ran it 2.0x faster
on an AVX2 CPU, and the whole tick 1.28x (``benchmarks/tick_latency.py --precisions
fp32,int8``; docs/journal.md, 2026-12-24), at a cost in accuracy that ``int8_error`` states on
recorded frames.

Weights are quantised per output channel, symmetric, from the weights alone; each activation
by one (min, max) range seen on calibration frames (``calibrate_depth_ranges``). Those ranges,
a few numbers, are what a policy file stores (``PolicySpec.depth_int8``): ``int8_depth_cnn``
rebuilds the same int8 module from the checkpoint's weights and them, on every load, so the
robot runs the int8 network that was evaluated without a pickled module on disk. Activations
use 7 of 8 bits (``reduce_range``): AVX2's 8-bit multiply-add saturates at full range.
"""

from __future__ import annotations

import copy
import warnings
from collections.abc import Iterable, Sequence

import torch
from torch import nn

Ranges = tuple[tuple[float, float], ...]
"""(min, max) of each activation observer, in the FX graph's order."""


def _qconfig_mapping():  # noqa: ANN202 - torch.ao's QConfigMapping
    from torch.ao.quantization import MinMaxObserver, PerChannelMinMaxObserver, QConfig, QConfigMapping

    return QConfigMapping().set_global(QConfig(
        activation=MinMaxObserver.with_args(dtype=torch.quint8, reduce_range=True),
        weight=PerChannelMinMaxObserver.with_args(dtype=torch.qint8, qscheme=torch.per_channel_symmetric),
    ))  # fmt: skip


def _prepared(depth_cnn: nn.Module, example: torch.Tensor) -> tuple[nn.Module, list[nn.Module]]:
    """An observed copy of ``depth_cnn`` (CPU, eval) and its activation observers in graph order."""
    from torch.ao.quantization import MinMaxObserver
    from torch.ao.quantization.quantize_fx import prepare_fx

    if torch.backends.quantized.engine != "x86":  # torch's default on x86-64; the ranges assume its kernels
        raise RuntimeError(f"the int8 depth CNN needs PyTorch's x86 quantisation engine, this process uses "
                           f"{torch.backends.quantized.engine!r}")  # fmt: skip
    model = copy.deepcopy(depth_cnn).cpu().eval().to(memory_format=torch.contiguous_format)
    with warnings.catch_warnings():  # the FX flow's deprecation notice, once per call
        warnings.simplefilter("ignore")
        prepared = prepare_fx(model, _qconfig_mapping(), example_inputs=(example.cpu(),))
    observers = [m for m in prepared.modules() if isinstance(m, MinMaxObserver)]
    return prepared, observers


def calibrate_depth_ranges(depth_cnn: nn.Module, frames: Iterable[torch.Tensor]) -> Ranges:
    """The activation ranges of ``depth_cnn`` on ``frames``: batches (N, 1, H, W) of depth in
    [0, 1] as the runner feeds it (``PreparedFrame.depth``)."""
    batches = [f.detach().float().cpu() for f in frames]
    if not batches:
        raise ValueError("calibrating the int8 depth CNN needs at least one frame")
    prepared, observers = _prepared(depth_cnn, batches[0][:1])
    with torch.inference_mode():
        for batch in batches:
            prepared(batch)
    return tuple((float(o.min_val), float(o.max_val)) for o in observers)


def int8_depth_cnn(depth_cnn: nn.Module, ranges: Sequence[Sequence[float]], *, image_size: int) -> nn.Module:
    """``depth_cnn`` in int8 on the CPU, with activation ``ranges`` from ``calibrate_depth_ranges``:
    (N, 1, S, S) float32 depth -> the same (N, C, S/32, S/32) float32 maps, approximately."""
    from torch.ao.quantization.quantize_fx import convert_fx

    prepared, observers = _prepared(depth_cnn, torch.zeros(1, 1, image_size, image_size))
    if len(observers) != len(ranges):
        raise ValueError(f"the int8 depth CNN has {len(observers)} activation ranges, the policy gives {len(ranges)}: "
                         "ranges calibrated for another depth CNN")  # fmt: skip
    for observer, (low, high) in zip(observers, ranges, strict=True):
        if not low <= high:
            raise ValueError(f"an int8 activation range must have min <= max, got ({low}, {high})")
        observer.min_val = torch.tensor(float(low))
        observer.max_val = torch.tensor(float(high))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return convert_fx(prepared)


def int8_error(depth_cnn: nn.Module, int8: nn.Module, frames: Iterable[torch.Tensor]) -> dict[str, float]:
    """How far the int8 maps are from the fp32 ones on ``frames``: the largest absolute
    difference relative to the largest fp32 activation (``max_rel``) and the RMS difference
    relative to the fp32 maps' RMS (``rms_rel``)."""
    reference = copy.deepcopy(depth_cnn).cpu().eval()
    worst, peak, sq_diff, sq_ref = 0.0, 0.0, 0.0, 0.0
    with torch.inference_mode():
        for batch in frames:
            want, got = reference(batch.float().cpu()), int8(batch.float().cpu())
            worst = max(worst, float((got - want).abs().max()))
            peak = max(peak, float(want.abs().max()))
            sq_diff += float(((got - want) ** 2).sum())
            sq_ref += float((want**2).sum())
    return {"max_rel": worst / max(peak, 1e-12), "rms_rel": (sq_diff / max(sq_ref, 1e-24)) ** 0.5}
