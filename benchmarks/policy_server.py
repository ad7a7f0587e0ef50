"""The policy-server protocol's cost per tick: a policy served over loopback against the same
policy in-process, on the same frames, in the same run.

- ``echo``: a policy that returns the measured joints (nothing to compute), so the difference
  is the protocol alone: encode, two loopback transfers, decode, the reader thread; at 96 px
  (the small preset) and 224 px (the paper's) frames;
- ``network`` (with ``--policy P.json``): that policy file's runner, in-process against
  ``xbg serve --policy P.json --threads 1``, frames at the network's size.

    python benchmarks/policy_server.py [--policy demo_out/policy.json] [--ticks 300]

Target: at most 3 ms added per tick (p50). Last line: JSON.
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from xbg.remote.client import RemotePolicy
from xbg.remote.server import PolicyHandler, serve
from xbg.spec.control import RunnerFrame
from xbg.spec.robot import ICUB_SIM


class EchoPolicy:
    name = "echo"

    def reset(self) -> None:
        pass

    def preprocess(self, frame: RunnerFrame) -> RunnerFrame:
        return frame

    def infer(self, frame: RunnerFrame) -> np.ndarray:
        return np.concatenate([frame.joint_pos_rad, frame.walk_goal])


def frames(n: int, size: int) -> list[RunnerFrame]:
    rng = np.random.default_rng(0)
    return [RunnerFrame(time_s=k / 30, rgb=rng.integers(0, 256, (size, size, 3), dtype=np.uint8),
                        depth_mm=rng.integers(300, 4000, (size, size), dtype=np.uint16),
                        motor_current=rng.normal(size=8), joint_pos_rad=rng.normal(0, 0.1, 21), walk_goal=np.zeros(3))
            for k in range(n)]  # fmt: skip


def tick_ms(policy: object, batch: list[RunnerFrame]) -> np.ndarray:
    policy.reset()  # type: ignore[attr-defined]
    out = []
    for frame in batch:
        t = time.perf_counter()
        policy.infer(policy.preprocess(frame))  # type: ignore[attr-defined]
        out.append((time.perf_counter() - t) * 1e3)
    return np.asarray(out[10:])  # the first ticks warm caches and the connection


def start(command: list[str], pattern: str) -> tuple[subprocess.Popen[str], str]:
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    for line in proc.stdout:
        match = re.search(pattern, line)
        if match:
            return proc, f"127.0.0.1:{match.group(1)}"
    raise RuntimeError(f"{command[0]} did not start serving")


def compare(local: object, address: str, batch: list[RunnerFrame]) -> dict[str, float]:
    remote = RemotePolicy(address, ICUB_SIM, timeout_s=5.0)
    remote.connect()
    a, b = tick_ms(local, batch), tick_ms(remote, batch)
    remote.close()
    return {"in_process_p50_ms": round(float(np.median(a)), 3), "served_p50_ms": round(float(np.median(b)), 3),
            "served_p99_ms": round(float(np.percentile(b, 99)), 3),
            "added_p50_ms": round(float(np.median(b) - np.median(a)), 3)}  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", type=Path, default=None)
    parser.add_argument("--ticks", type=int, default=300)
    parser.add_argument("--serve-echo", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.serve_echo:
        serve(lambda: PolicyHandler(EchoPolicy()), ready=lambda host, port: print(f"PORT {port}", flush=True))
        return
    figures: dict[str, object] = {}
    proc, address = start([sys.executable, __file__, "--serve-echo"], r"PORT (\d+)")
    try:
        for size in (96, 224):
            figures[f"echo_{size}px"] = compare(EchoPolicy(), address, frames(args.ticks, size))
    finally:
        proc.kill()
    if args.policy is not None:
        import torch

        from xbg.evaluate.experiment import image_size_of, network_policy
        from xbg.runtime.policy_spec import load_policy

        torch.set_num_threads(1)
        loaded = load_policy(args.policy)
        size = image_size_of(loaded.spec.checkpoint)
        proc, address = start([sys.executable, "-m", "xbg.cli.main", "serve", "--policy", str(args.policy), "--port", "0",
                               "--threads", "1"], r"at [\d.]+:(\d+)")  # fmt: skip
        try:
            figures[f"network_{size}px"] = compare(network_policy(loaded.spec, "cpu", "icub_sim"), address, frames(args.ticks, size))
        finally:
            proc.kill()
    figures["added_p50_ms_max"] = max(v["added_p50_ms"] for v in figures.values() if isinstance(v, dict))
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
