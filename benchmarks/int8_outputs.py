"""What an int8 depth CNN changes in a policy's outputs, and what it saves, on recorded windows.

An int8 policy file (``xbg policy --depth-int8 DATASET``) and the same policy in fp32 stream
the same recorded episodes through the runtime's runner with the recorded state fed back
(teacher forcing, ``xbg.evaluate.offline_predict``), in the same run:

- the RMS and largest difference of the outputs (rad for the 21 joints, full scale for the 3
  walking values), beside the fp32 policy's own RMS error against the recorded targets (the
  scale a change in the outputs has to be read against);
- the wall time of the whole stream per policy (reading and preprocessing included), and its
  ratio (``int8_speedup``).

    python benchmarks/int8_outputs.py --policy P_INT8.json --dataset demo_out/dataset [--episodes 6]

The episodes are the joint network's validation episodes (never trained on). Last line: JSON.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

import numpy as np
import torch

from xbg.dataset.reader import Dataset
from xbg.evaluate.offline_predict import predict_episode
from xbg.runtime.policy_spec import build_runner, load_policy


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--policy", type=Path, required=True, help="a policy file with depth_int8")
    parser.add_argument("--dataset", type=Path, required=True)
    parser.add_argument("--episodes", type=int, default=6, help="validation episodes streamed")
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    int8 = load_policy(args.policy).spec
    if int8.depth_int8 is None:
        raise SystemExit(f"{args.policy}: not an int8 policy (make one with xbg policy --depth-int8 DATASET)")
    fp32 = dataclasses.replace(int8, depth_int8=None)
    info = json.loads((int8.checkpoint / "checkpoint.json").read_text())
    dataset = Dataset(args.dataset)
    episodes = [dataset.episode(e) for e in info["val_episodes"][: args.episodes]]
    for ep in episodes:  # read once untimed, so neither policy's stream pays a cold disk
        ep.load("rgb"), ep.load("depth_mm")
    outputs, wall_s = {}, {}
    for name, spec in (("fp32", fp32), ("int8", int8)):
        runner = build_runner(spec)
        start = time.perf_counter()
        pairs = [predict_episode(runner, ep) for ep in episodes]
        wall_s[name] = time.perf_counter() - start
        outputs[name] = np.concatenate([p for p, _ in pairs])
        target = np.concatenate([t for _, t in pairs])
    diff, error = outputs["int8"] - outputs["fp32"], outputs["fp32"] - target

    def rms(x: np.ndarray) -> float:
        return float(np.sqrt(np.mean(x**2)))

    result = {
        "windows": len(diff), "episodes": len(episodes),
        "int8_minus_fp32_rms": {"joints_rad": rms(diff[:, :21]), "walk": rms(diff[:, 21:])},
        "int8_minus_fp32_max": {"joints_rad": float(np.abs(diff[:, :21]).max()), "walk": float(np.abs(diff[:, 21:]).max())},
        "fp32_minus_target_rms": {"joints_rad": rms(error[:, :21]), "walk": rms(error[:, 21:])},
        "wall_s": wall_s, "int8_speedup": wall_s["fp32"] / wall_s["int8"], "torch_threads": torch.get_num_threads(),
    }  # fmt: skip
    print(f"{result['windows']} windows: int8 - fp32 RMS {result['int8_minus_fp32_rms']['joints_rad']:.4f} rad on the joints "
          f"(fp32 - target {result['fp32_minus_target_rms']['joints_rad']:.4f}); {wall_s['fp32']:.1f} s fp32, "
          f"{wall_s['int8']:.1f} s int8")  # fmt: skip
    print(json.dumps(result))


if __name__ == "__main__":
    main()
