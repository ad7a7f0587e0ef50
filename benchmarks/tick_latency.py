"""Per-tick latency of the paper's RGB-D network in the 30 Hz runtime vs the reference loop.

Measured in one run on the same machine:

* ``cached``: ``PolicyRunner`` ticks: preprocess a 640x480 RGB-D frame (resize + crop to
  224, depth units, z-score), encode that one frame (YOLOv8n + depth CNN + fusion + proprio
  MLP) and run the 16-step LSTM over the cached window; fp32, and bf16 (convolutions in
  bf16 weights, LSTM fp32), both channels-last.
* ``recompute``: the reference's loop (the authors' deployment) with the same numerics: every
  tick a full forward over all 16 frames of the window (features recomputed for 15 frames
  it already saw); plus the reference exactly (fp32, NCHW, recompute, the fusion a convolution) once.
* ``int8``: the cached fp32 tick with the depth CNN in int8 (``xbg.model.int8``), its
  activation ranges calibrated on 30 of the benchmark's frames and its error against the
  fp32 depth CNN measured on the other 30 (``depth_int8_error``); ``int8_speedup_p50`` is
  fp32's p50 over int8's.
* ``fp32_fusion_as_convolution``: the cached fp32 tick with the 7x7 fusion computed as a
  convolution, as it was before ``MapFusion`` (the baseline of ``fusion_speedup_p50``).

The network has random weights (latency does not depend on their values) at the paper's
shapes (``model_preset("paper")``: 224 px, hidden 512, 18.4 M parameters). FLOPs per tick
come from ``torch.utils.flop_counter`` (multiply-add = 2 FLOPs). The last line is one JSON
object. Targets (issue 5): cached p99 <= 33 ms per tick and >= 15x faster than recompute.
One torch thread by default (``xbg run``'s default): on this shared 2-core CPU two OpenMP
threads spin against the other processes and were several times slower (``--threads 2``).
"""

from __future__ import annotations

import argparse
import json
import os
import time
from collections.abc import Callable

import numpy as np
import torch

from _baselines import fusion_as_convolution
from xbg.dataset.stats import NormStats
from xbg.model.config import model_preset
from xbg.model.int8 import calibrate_depth_ranges, int8_error
from xbg.model.xbg_net import XBGNet
from xbg.runtime.runner import PolicyRunner, RunnerConfig
from xbg.spec.control import RunnerFrame
from xbg.spec.robot import ERGOCUB


def _frames(n: int, seed: int = 0) -> list[RunnerFrame]:
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:480, 0:640].astype(np.float32)
    out = []
    for i in range(n):
        rgb = np.clip(np.stack([xx / 3.2, yy / 2.4, (xx + yy + 7 * i) % 255], -1) + rng.normal(0, 3, (480, 640, 3)), 0, 255)
        depth = 800 + 2500 * yy / 480 + 300 * np.sin((xx + i) / 40)
        out.append(RunnerFrame(time_s=i / 30.0, rgb=rgb.astype(np.uint8), depth_mm=depth.astype(np.uint16),
                               motor_current=rng.normal(0, 1, 8), joint_pos_rad=rng.normal(0, 0.3, 21),
                               walk_goal=np.zeros(3)))  # fmt: skip
    return out


def _stats() -> NormStats:
    n = ERGOCUB.state_dim
    return NormStats(names=ERGOCUB.state_names, mean=np.zeros(n), std=np.ones(n), n_frames=2, episodes=("bench",))


def _sync(device: str) -> None:
    if device.startswith("cuda"):
        torch.cuda.synchronize()


def _percentiles(ms: list[float]) -> dict[str, float]:
    a = np.asarray(ms)
    return {"p50_ms": float(np.percentile(a, 50)), "p90_ms": float(np.percentile(a, 90)),
            "p99_ms": float(np.percentile(a, 99)), "max_ms": float(a.max()), "n": int(len(a))}  # fmt: skip


def _runner(model: XBGNet, *, bf16: bool, device: str, channels_last: bool) -> PolicyRunner:
    return PolicyRunner(model, _stats(), ERGOCUB, config=RunnerConfig(bf16=bf16, device=device, channels_last=channels_last,
                                                          schedule="now"))  # compute, not timing


def bench_cached(runner: PolicyRunner, frames: list[RunnerFrame], *, ticks: int, device: str) -> dict[str, float]:
    need = runner.frames_needed
    for f in frames[:need]:  # warm-up: fill the 46-frame cache (not timed)
        runner.push(f)
    total, pre, inf, cpu = [], [], [], []
    for k in range(ticks):
        f = frames[need + k % (len(frames) - need)]
        f = RunnerFrame(**{**f.__dict__, "time_s": (need + k) / 30.0})
        c0 = time.process_time()
        t0 = time.perf_counter()
        prepared = runner.preprocess(f)
        _sync(device)
        t1 = time.perf_counter()
        out = runner.infer(prepared)
        _sync(device)
        t2 = time.perf_counter()
        cpu.append((time.process_time() - c0) * 1e3)
        assert out is not None and np.isfinite(out).all()
        total.append((t2 - t0) * 1e3)
        pre.append((t1 - t0) * 1e3)
        inf.append((t2 - t1) * 1e3)
    # CPU time summed over threads: the compute cost, robust to other processes on the machine
    return {**_percentiles(total), "preprocess_p50_ms": float(np.median(pre)), "inference_p50_ms": float(np.median(inf)),
            "cpu_time_p50_ms": float(np.median(cpu))}  # fmt: skip


def _window(frames: list[RunnerFrame], runner: PolicyRunner, last: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    prepared = [runner.preprocess(frames[last - 3 * (15 - i)]) for i in range(16)]
    return (torch.cat([p.rgb for p in prepared])[None], torch.cat([p.depth for p in prepared])[None],
            torch.cat([p.state for p in prepared])[None])  # fmt: skip


def bench_recompute(runner: PolicyRunner, frames: list[RunnerFrame], *, ticks: int, device: str) -> dict[str, float]:
    """The reference loop with the same network and numerics: preprocess the newest frame,
    then a full forward over all 16 frames every tick."""
    model = runner.model
    rgb, depth, state = _window(frames, runner, 45)
    b, t = state.shape[:2]
    times = []
    for k in range(ticks + 1):
        t0 = time.perf_counter()
        runner.preprocess(frames[45 + k % 5])
        with torch.inference_mode():
            feats = model.encode_frames(rgb[0], depth[0], state[0]).float()  # what forward() does, per dtype
            out = model.temporal(feats.reshape(b, t, -1))
        _sync(device)
        if k > 0:  # the first call pays one-off allocation costs
            times.append((time.perf_counter() - t0) * 1e3)
        assert torch.isfinite(out).all()
    return _percentiles(times)


def flops(fn: Callable[[], object]) -> int:
    from torch.utils.flop_counter import FlopCounterMode

    with FlopCounterMode(display=False) as counter:
        fn()
    return int(counter.get_total_flops())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--ticks", type=int, default=150, help="timed cached ticks per precision")
    parser.add_argument("--recompute-ticks", type=int, default=6, help="timed reference ticks per precision")
    parser.add_argument("--device", default="cpu", help="cpu or cuda")
    parser.add_argument("--no-channels-last", action="store_true", help="keep NCHW layout (for comparison)")
    parser.add_argument("--threads", type=int, default=1,
                        help="torch CPU threads (default 1, as xbg run; 0: torch's choice)")  # fmt: skip
    parser.add_argument("--precisions", default="fp32,bf16,int8",
                        help="comma-separated fp32, bf16, int8 (the depth CNN; CPU only); bf16 is several times "
                             "slower than fp32 on a CPU without AVX512-BF16/AMX")  # fmt: skip
    args = parser.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    model = XBGNet(model_preset("paper")).eval().to(args.device)
    frames = _frames(60)
    results: dict[str, object] = {"device": args.device, "torch_threads": torch.get_num_threads(),
                                  "loadavg_1min_before": os.getloadavg()[0],
                                  "params": sum(p.numel() for p in model.parameters())}  # fmt: skip
    cl = not args.no_channels_last
    for name, bf16 in (("fp32", False), ("bf16", True)):
        if name not in args.precisions.split(","):
            continue
        runner = _runner(model, bf16=bf16, device=args.device, channels_last=cl)
        cached = bench_cached(runner, frames, ticks=args.ticks, device=args.device)
        recompute = bench_recompute(runner, frames, ticks=args.recompute_ticks, device=args.device)
        results[name] = {"cached": cached, "recompute": recompute,
                         "speedup_p50": recompute["p50_ms"] / cached["p50_ms"],
                         "meets_p99_33ms": cached["p99_ms"] <= 33.0}  # fmt: skip
        print(f"{name}: cached p50 {cached['p50_ms']:.1f} ms p99 {cached['p99_ms']:.1f} ms | recompute p50 "
              f"{recompute['p50_ms']:.1f} ms | x{recompute['p50_ms'] / cached['p50_ms']:.1f}", flush=True)  # fmt: skip
    if "int8" in args.precisions.split(","):
        fp32_runner = _runner(model, bf16=False, device=args.device, channels_last=cl)
        depth = torch.cat([fp32_runner.preprocess(f).depth.float() for f in frames])
        ranges = calibrate_depth_ranges(model.depth_cnn, depth[:30].split(10))
        runner = PolicyRunner(model, _stats(), ERGOCUB, config=RunnerConfig(device=args.device, channels_last=cl,
                                                                            schedule="now", depth_int8=ranges))  # fmt: skip
        cached = bench_cached(runner, frames, ticks=args.ticks, device=args.device)
        results["int8"] = {"cached": cached, "meets_p99_33ms": cached["p99_ms"] <= 33.0,
                           "depth_int8_error": int8_error(model.depth_cnn, runner.model.depth_cnn, depth[30:].split(10))}  # fmt: skip
        if "fp32" in results:
            results["int8_speedup_p50"] = results["fp32"]["cached"]["p50_ms"] / cached["p50_ms"]  # type: ignore[index]
        print(f"int8 depth CNN: cached p50 {cached['p50_ms']:.1f} ms p99 {cached['p99_ms']:.1f} ms", flush=True)
    if "fp32" in results:
        with fusion_as_convolution():
            before = bench_cached(_runner(model, bf16=False, device=args.device, channels_last=cl), frames,
                                  ticks=args.ticks, device=args.device)  # fmt: skip
        results["fp32_fusion_as_convolution"] = before
        results["fusion_speedup_p50"] = before["p50_ms"] / results["fp32"]["cached"]["p50_ms"]  # type: ignore[index]
    # The reference exactly: fp32, NCHW, recompute every tick.
    with fusion_as_convolution():
        reference = bench_recompute(_runner(model, bf16=False, device=args.device, channels_last=False), frames,
                                    ticks=max(2, args.recompute_ticks // 2), device=args.device)  # fmt: skip
    best = min(results[p]["cached"]["p50_ms"] for p in ("fp32", "bf16", "int8") if p in results)  # type: ignore[index]
    results["reference_fp32_nchw_recompute"] = {**reference, "speedup_p50_vs_best_cached": reference["p50_ms"] / best}
    runner = _runner(model, bf16=False, device=args.device, channels_last=False)
    p = runner.preprocess(frames[0])
    window = torch.zeros(1, 16, model.config.feature_dim, device=args.device)
    rgb, depth, state = _window(frames, runner, 45)
    with torch.inference_mode():
        tick_flops = flops(lambda: model.encode_frames(p.rgb, p.depth, p.state)) + flops(lambda: model.temporal(window))
        recompute_flops = flops(lambda: model(rgb, depth, state))
    results["gflops_per_tick"] = {"cached": tick_flops / 1e9, "recompute": recompute_flops / 1e9,
                                  "ratio": recompute_flops / tick_flops}  # fmt: skip
    results["loadavg_1min_after"] = os.getloadavg()[0]
    print(json.dumps(results))


if __name__ == "__main__":
    main()
