"""Training step of the ``small`` preset (96 px, batch 64 in runs of 8, cached backbone
features, bf16 autocast, channels_last): the reference depth stem against the unshuffle stem.

Both networks train on the same synthetic batch in the same run, interleaved round robin so
that a shared CPU's load affects them alike; median of ``--iters`` steps after ``--warmup``.
The DataLoader is not included (the demo's profile put it at ~15 % of a step).
Last line: one JSON object with the step times and the ratio.

    python benchmarks/depth_stem.py          # ~1 min on 2 cores
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import torch
import torch.nn.functional as F

from xbg.model.config import model_preset
from xbg.model.xbg_net import XBGNet


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=64)
    parser.add_argument("--group", type=int, default=8)
    parser.add_argument("--image", type=int, default=96)
    parser.add_argument("--warmup", type=int, default=3)
    parser.add_argument("--iters", type=int, default=20)
    parser.add_argument("--threads", type=int, default=0, help="torch threads (0 = leave torch's default)")
    args = parser.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    steps_per_window, s = 16, args.image
    runs = args.batch // args.group
    distinct = runs * (steps_per_window + args.group - 1)
    gen = torch.Generator().manual_seed(0)
    depth = torch.rand(distinct, 1, s, s, generator=gen)
    state = torch.randn(distinct, 32, generator=gen)
    features = torch.randn(distinct, 256, s // 32, s // 32, generator=gen)
    target = torch.randn(runs * args.group, 24, generator=gen)
    frame_index = torch.stack([r * (steps_per_window + args.group - 1) + w + torch.arange(steps_per_window)
                               for r in range(runs) for w in range(args.group)])  # fmt: skip

    def make_step(stem: str):
        torch.manual_seed(0)
        model = XBGNet(model_preset("small", image_size=s, depth_stem=stem)).train().set_channels_last()
        opt = torch.optim.Adam([p for p in model.parameters() if p.requires_grad], lr=1e-3)
        x = depth.contiguous(memory_format=torch.channels_last)

        def step() -> None:
            with torch.autocast("cpu", dtype=torch.bfloat16):
                pred = model(None, x, state, rgb_features=features, frame_index=frame_index)
            loss = F.mse_loss(pred.last.float(), target)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()

        return step

    steps = {"pool_stem_s": make_step("pool"), "unshuffle_stem_s": make_step("unshuffle")}
    for step in steps.values():
        for _ in range(args.warmup):
            step()
    times: dict[str, list[float]] = {key: [] for key in steps}
    for _ in range(args.iters):
        for key, step in steps.items():
            t0 = time.perf_counter()
            step()
            times[key].append(time.perf_counter() - t0)
    results: dict[str, object] = {"threads": torch.get_num_threads(), "batch_windows": args.batch,
                                  "distinct_frames": distinct, "image_px": s, "iters": args.iters}  # fmt: skip
    for key, values in times.items():
        results[key] = round(statistics.median(values), 4)
        print(f"{key:18s} median {1000 * statistics.median(values):7.1f} ms")
    results["speedup_unshuffle_vs_pool"] = round(results["pool_stem_s"] / results["unshuffle_stem_s"], 2)  # type: ignore[operator]
    print(json.dumps(results))


if __name__ == "__main__":
    main()
