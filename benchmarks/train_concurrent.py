"""Two trainings of the demo's network: one after another, against side by side.

The demo trains a network and its walking network (``DemoConfig.walking_network``) on the
same data. Measured in one run, on the same 96 px dataset (generated: a moving blob; or
``--dataset DIR``, e.g. a demo's ``demo_out/dataset``), the demo's ``train_config`` (the ``small`` preset, the network and its ``walk_weight`` 4 walking network),
``--epochs`` each:

- baseline: one after another in this process, on torch's default threads (all cores);
- xbg: ``xbg.train.concurrent.train_concurrently`` with 2 workers, each on the threads
  divided between them (1 each on 2 cores).

Figures: wall seconds of each, and the ratio. Last line: JSON.

    python benchmarks/train_concurrent.py                               # ~1 min on 2 cores
    python benchmarks/train_concurrent.py --dataset demo_out/dataset    # ~15 min: the demo's data
"""

from __future__ import annotations

import argparse
import json
import shutil
import tempfile
import time
from pathlib import Path

import torch

from train_throughput import make_dataset
from xbg.demo import DemoConfig, train_config
from xbg.train.concurrent import train_concurrently
from xbg.train.loop import train


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=8)
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--epochs", type=int, default=2)
    parser.add_argument("--dataset", type=Path, default=None, help="train on this dataset instead of a generated one")
    args = parser.parse_args()
    root = Path(tempfile.mkdtemp(prefix="xbg-concurrent-bench-"))
    try:
        dataset = args.dataset or make_dataset(root / "ds", episodes=args.episodes, frames=args.frames)
        demo = DemoConfig(train_overrides={"epochs": args.epochs}, progress=False)

        def pair(out: Path) -> list:
            return [train_config(dataset, out, demo), train_config(dataset, out, demo, walking=True)]

        t0 = time.perf_counter()
        for config in pair(root / "sequential"):
            train(config)
        sequential_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        train_concurrently(pair(root / "side_by_side"), workers=2, progress=False)
        concurrent_s = time.perf_counter() - t0
        result = {
            "dataset": "generated" if args.dataset is None else str(args.dataset),
            "trainings": 2, "epochs": args.epochs, "threads": torch.get_num_threads(),
            "sequential_s": round(sequential_s, 1), "side_by_side_s": round(concurrent_s, 1),
            "speedup": round(sequential_s / concurrent_s, 2),
        }  # fmt: skip
        print(json.dumps(result))
    finally:
        shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()
