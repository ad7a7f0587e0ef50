"""Closed-loop evaluation in one process against ``--workers`` processes, on the same trials.

Measured in one run: ``run_experiment`` on ``--trials`` trials of each of hand wave, walk and
idle (96 px, the ``small`` preset with random weights and a second one as its walking network,
as the demo evaluates; speed does not depend on the weights), one torch thread per process:

- baseline: ``workers=1``, every trial in this process;
- xbg: ``workers=N`` (``xbg.evaluate.workers``), each worker with its own simulator and networks.

Figures: wall seconds of each, the ratio, and whether the trials came out the same. Last
line: JSON.

    python benchmarks/eval_workers.py       # ~3 min on 2 cores
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from dataclasses import replace
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import torch  # noqa: E402

from eval_rollout import _small_checkpoint  # noqa: E402
from xbg.evaluate.experiment import ExperimentConfig, run_experiment  # noqa: E402
from xbg.evaluate.rollout import EvalConfig  # noqa: E402
from xbg.runtime.policy_spec import PolicySpec  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=2)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        checkpoint, walking = _small_checkpoint(root / "joints"), _small_checkpoint(root / "walking")
        evaluation = EvalConfig(behaviours=("handwave", "walk", "idle"), trials=args.trials, thumbnails=0)
        policy = root / "policy.json"
        PolicySpec(checkpoint=checkpoint, walking_checkpoint=walking, walk_start_agree=0.2).write(policy)
        config = ExperimentConfig(policy=policy, evaluation=evaluation, progress=False)  # the small preset's 96 px
        t0 = time.perf_counter()
        alone = run_experiment(replace(config, out_dir=root / "alone"))
        alone_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        split = run_experiment(replace(config, out_dir=root / "split", workers=args.workers))
        split_s = time.perf_counter() - t0
    result = {
        "benchmark": "eval_workers", "trials": len(alone["trials"]), "workers": args.workers, "torch_threads": 1,
        "one_process_s": round(alone_s, 1), "workers_s": round(split_s, 1), "speedup": round(alone_s / split_s, 2),
        "same_trials": split["trials"] == alone["trials"],
    }  # fmt: skip
    print(json.dumps(result))


if __name__ == "__main__":
    main()
