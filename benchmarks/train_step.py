"""Training step time of the full RGB-D XBG network (paper preset, 224 px), batch 8 windows x 16.

Measured in the same run on the same device, median of ``--iters`` steps after ``--warmup``,
the variants interleaved round robin so that a shared CPU's load affects them alike:
- reference: a straightforward re-implementation of the authors' step: per window, decode
  its 16 RGB + 16 depth PNGs with PIL (224 px, already resized: cheaper than the reference's
  640x480 decode + resize, so this favours the baseline) and convert to float; the frozen
  YOLOv8n recomputed every step with BatchNorm in train mode; depth CNN in the reference's
  conv -> ReLU -> pool order; NCHW; fp32; Adam.
- xbg fp32 / bf16: uint8 windows converted on the device, BN eval, channels_last, depth CNN
  pooling before its ReLUs (exactly equivalent), backbone recomputed, fp32 or bf16 autocast.
- xbg bf16 + feature cache: backbone features taken from the cache (the steady state when
  augmentation is off) plus the amortised cost of computing each frame's features once: a
  frame is used by 16 windows x 3 phases = 48 windows, so 1/48 of a backbone pass over the
  batch's frames is added (measured here too).
- xbg bf16 + cache + grouped: as above, but the batch's windows are runs of ``--group``
  neighbours 3 frames apart (``TrainConfig.group_windows``), so the batch holds
  ``batch / group * (16 + group - 1)`` distinct frames and each is encoded once
  (``XBGNet.forward(frame_index=...)``, same loss and gradients as repeating them).
Last line: one JSON object with every figure and the ratios.

    python benchmarks/train_step.py               # CPU, ~3-4 min on 2 cores
    python benchmarks/train_step.py --device cuda --batch 64
"""

from __future__ import annotations

import argparse
import io
import json
import statistics
import time
from collections.abc import Callable

import numpy as np
import torch
import torch.nn.functional as F
from PIL import Image

from xbg.model.backbone import BackboneConfig
from xbg.model.config import model_preset
from xbg.model.depth_cnn import POOL_AFTER
from xbg.model.xbg_net import NetOutputs, XBGNet
from xbg.spec.timing import TIMING

FRAME_REUSE = 48  # windows that contain a given frame: 16 steps x 3 phases


def synthetic_windows(b: int, t: int, size: int, seed: int = 0) -> dict[str, np.ndarray]:
    """Camera-like frames: smooth gradients + noise (so PNG decode cost is realistic)."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:size, 0:size]
    base = np.stack([xx, yy, (xx + yy) // 2], -1).astype(np.float32) * (255 / size)
    rgb = np.clip(base[None, None] + rng.normal(0, 12, (b, t, size, size, 3)), 0, 255).astype(np.uint8)
    depth_mm = np.clip(1500 + 8 * xx[None, None] + rng.normal(0, 30, (b, t, size, size)), 0, 10000).astype(np.uint16)
    return {"rgb": rgb, "depth_mm": depth_mm, "state": rng.standard_normal((b, t, 32)).astype(np.float32),
            "target": rng.standard_normal((b, 24)).astype(np.float32)}


def encode_pngs(data: dict[str, np.ndarray]) -> list[tuple[list[bytes], list[bytes]]]:
    out = []
    for rgb_w, depth_w in zip(data["rgb"], data["depth_mm"], strict=True):
        rgbs, depths = [], []
        for rgb, depth in zip(rgb_w, depth_w, strict=True):
            buf = io.BytesIO()
            Image.fromarray(rgb).save(buf, format="PNG")
            rgbs.append(buf.getvalue())
            buf = io.BytesIO()
            Image.fromarray(depth).save(buf, format="PNG")  # 16-bit grayscale
            depths.append(buf.getvalue())
        out.append((rgbs, depths))
    return out


def decode_window(rgbs: list[bytes], depths: list[bytes]) -> tuple[torch.Tensor, torch.Tensor]:
    """As the reference's __getitem__: PIL decode, [0, 1] floats, depth clamped at 4 m."""
    rgb = np.stack([np.asarray(Image.open(io.BytesIO(b)).convert("RGB")) for b in rgbs])
    depth = np.stack([np.asarray(Image.open(io.BytesIO(b)), dtype=np.float64) for b in depths])
    rgb_t = torch.from_numpy(rgb).permute(0, 3, 1, 2).float() / 255.0
    depth_t = torch.from_numpy(np.minimum(depth, 4000.0) / 4000.0).float()[:, None]
    return rgb_t, depth_t


def sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--batch", type=int, default=8, help="windows per step")
    parser.add_argument("--steps", type=int, default=16, help="frames per window")
    parser.add_argument("--image", type=int, default=TIMING.image_size)
    parser.add_argument("--warmup", type=int, default=1)
    parser.add_argument("--iters", type=int, default=2)
    parser.add_argument("--threads", type=int, default=0, help="torch threads (0 = leave torch's default)")
    parser.add_argument("--group", type=int, default=8, help="windows per run for the grouped variant")
    parser.add_argument("--skip-reference", action="store_true")
    args = parser.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    device = torch.device(args.device)
    b, t, s = args.batch, args.steps, args.image
    data = synthetic_windows(b, t, s)
    pngs = encode_pngs(data)
    state = torch.from_numpy(data["state"]).to(device)
    target = torch.from_numpy(data["target"]).to(device)
    rgb_u8 = torch.from_numpy(data["rgb"]).permute(0, 1, 4, 2, 3).contiguous().to(device)
    depth_u16 = torch.from_numpy(data["depth_mm"].astype(np.int32)).to(device)
    results: dict[str, object] = {"device": str(device), "torch": torch.__version__, "threads": torch.get_num_threads(),
                                  "batch_windows": b, "frames_per_window": t, "image_px": s, "iters": args.iters}

    def make_model(bn: str) -> tuple[XBGNet, torch.optim.Optimizer]:
        torch.manual_seed(0)
        model = XBGNet(model_preset("paper", image_size=s, backbone=BackboneConfig(bn=bn))).to(device).train()  # type: ignore[arg-type]
        return model, torch.optim.Adam([p for p in model.parameters() if p.requires_grad], lr=3e-4)

    def optimise(model: XBGNet, opt: torch.optim.Optimizer, out: NetOutputs) -> None:
        loss = F.mse_loss(out.last.float(), target)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()

    # --- the steps being compared -----------------------------------------------------------
    steps: dict[str, Callable[[], None]] = {}
    if not args.skip_reference:
        ref, ref_opt = make_model("train")
        # The reference's layer order conv -> ReLU -> pool (xbg pools first; same function).
        assert ref.depth_cnn is not None
        convs = [m for m in ref.depth_cnn.layers if isinstance(m, torch.nn.Conv2d)]
        ref.depth_cnn.layers = torch.nn.Sequential(*[
            layer for i, conv in enumerate(convs)
            for layer in ([conv, torch.nn.ReLU(inplace=True)] + ([torch.nn.MaxPool2d(2, 2)] if i in POOL_AFTER else []))
        ])

        def reference_step() -> None:
            windows = [decode_window(r, d) for r, d in pngs]
            rgb = torch.stack([w[0] for w in windows]).to(device)
            depth = torch.stack([w[1] for w in windows]).to(device)
            optimise(ref, ref_opt, ref(rgb, depth, state))

        t0 = time.perf_counter()
        for r, d in pngs:
            decode_window(r, d)
        results["reference_decode_s"] = time.perf_counter() - t0
        steps["reference_s"] = reference_step

    model, opt = make_model("eval")
    model.set_channels_last()

    def inputs() -> tuple[torch.Tensor, torch.Tensor]:
        rgb = rgb_u8.float().div_(255.0)
        depth = (depth_u16.clamp(max=4000).float() / 4000.0)[:, :, None]
        return rgb, depth

    def xbg_step(dtype: torch.dtype | None, features: torch.Tensor | None = None) -> Callable[[], None]:
        def step() -> None:
            rgb, depth = inputs()
            with torch.autocast(device.type, dtype=dtype or torch.float32, enabled=dtype is not None):
                pred = model(None if features is not None else rgb, depth, state, rgb_features=features)
            optimise(model, opt, pred)
        return step

    def backbone_pass() -> None:
        rgb, _ = inputs()
        with torch.no_grad(), torch.autocast(device.type, dtype=torch.bfloat16):
            model.rgb_features(rgb.flatten(0, 1).contiguous(memory_format=torch.channels_last))

    with torch.no_grad(), torch.autocast(device.type, dtype=torch.bfloat16):
        feats = model.rgb_features(inputs()[0].flatten(0, 1)).float().reshape(b, t, 256, s // 32, s // 32)
    group = min(args.group, b)
    runs = b // group
    distinct = runs * (t + group - 1)
    frame_index = torch.stack([r * (t + group - 1) + w + torch.arange(t) for r in range(runs) for w in range(group)]).to(device)
    grouped = {"depth": inputs()[1].flatten(0, 1)[:distinct], "state": state.flatten(0, 1)[:distinct],
               "features": feats.flatten(0, 1)[:distinct]}  # fmt: skip
    results["grouped_distinct_frames"] = distinct

    def grouped_step() -> None:
        with torch.autocast(device.type, dtype=torch.bfloat16):
            pred = model(None, grouped["depth"], grouped["state"], rgb_features=grouped["features"],
                         frame_index=frame_index)
        optimise(model, opt, pred)

    steps["xbg_fp32_s"] = xbg_step(None)
    steps["xbg_bf16_s"] = xbg_step(torch.bfloat16)
    steps["xbg_bf16_cache_hit_s"] = xbg_step(torch.bfloat16, feats)
    if runs * group == b:
        steps["xbg_bf16_cache_hit_grouped_s"] = grouped_step
    steps["backbone_bf16_pass_s"] = backbone_pass

    # Round robin: every measurement sees the same machine load (the CPU may be shared).
    for step in steps.values():
        for _ in range(args.warmup):
            step()
    times: dict[str, list[float]] = {key: [] for key in steps}
    for _ in range(args.iters):
        for key, step in steps.items():
            sync(device)
            t0 = time.perf_counter()
            step()
            sync(device)
            times[key].append(time.perf_counter() - t0)
    for key, values in times.items():
        results[key] = statistics.median(values)
    # Each frame's features are computed once per training, whatever the grouping.
    amortised = float(results["backbone_bf16_pass_s"]) / FRAME_REUSE  # type: ignore[arg-type]
    results["xbg_bf16_cached_s"] = float(results["xbg_bf16_cache_hit_s"]) + amortised  # type: ignore[arg-type]
    if "xbg_bf16_cache_hit_grouped_s" in results:
        results["xbg_bf16_cached_grouped_s"] = float(results["xbg_bf16_cache_hit_grouped_s"]) + amortised  # type: ignore[arg-type]

    variants = ("xbg_fp32_s", "xbg_bf16_s", "xbg_bf16_cached_s", "xbg_bf16_cached_grouped_s")
    for key in ("reference_s", *variants):
        if key in results:
            results[key.replace("_s", "_windows_per_s")] = b / float(results[key])  # type: ignore[arg-type]
    if "reference_s" in results:
        ref_s = float(results["reference_s"])  # type: ignore[arg-type]
        for key in (k for k in variants if k in results):
            results["speedup_" + key[:-2] + "_vs_reference"] = ref_s / float(results[key])  # type: ignore[arg-type]
        results["target_3x_met"] = ref_s / float(results["xbg_bf16_cached_s"]) >= 3.0  # type: ignore[arg-type]
    for key, value in results.items():
        print(f"{key:>40}: {value:.4g}" if isinstance(value, float) else f"{key:>40}: {value}")
    print(json.dumps(results))


if __name__ == "__main__":
    main()
