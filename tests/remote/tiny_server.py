"""A tiny policy served over xbg-policy-1, run as its own process by the tests.

    python tiny_server.py [--stall-at K --stall-s S] [--die-at K] [--nan-at K] [--garbage-at K]

Prints ``PORT <n>`` once listening. ``TinyPolicy`` is deterministic and keeps state across
ticks, so a served run and an in-process run can be compared command for command.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

from xbg.remote.server import PolicyHandler, serve
from xbg.spec.control import RunnerFrame


class TinyPolicy:
    """Proposes the measured joints with the right shoulder pitched by a ramp of its own tick
    count, and a walking goal that follows the mean of the image."""

    name = "tiny"

    def __init__(self) -> None:
        self.ticks = 0

    def reset(self) -> None:
        self.ticks = 0

    def preprocess(self, frame: RunnerFrame) -> RunnerFrame:
        return frame

    def infer(self, frame: RunnerFrame) -> np.ndarray | None:
        self.ticks += 1
        if self.ticks <= 2:
            return None  # a warm-up, as a window-filling network has
        joints = np.asarray(frame.joint_pos_rad, np.float64).copy()
        joints[14] -= 0.002 * self.ticks
        walk = np.array([float(np.mean(frame.rgb)) / 255.0 - 0.5, 0.0, float(np.mean(frame.depth_mm)) / 1e5])
        return np.concatenate([joints, walk])


class FaultyHandler(PolicyHandler):
    def __init__(self, args: argparse.Namespace) -> None:
        super().__init__(TinyPolicy())
        self.args, self.requests = args, 0

    def act(self, observation: dict[str, np.ndarray], time_s: float) -> np.ndarray | None:
        self.requests += 1
        if self.requests == self.args.die_at:
            os._exit(3)  # killed mid-evaluation: no reply, the socket closes
        if self.requests == self.args.stall_at:
            time.sleep(self.args.stall_s)
        action = super().act(observation, time_s)
        if self.requests == self.args.nan_at and action is not None:
            action = np.full_like(action, np.nan)
        if self.requests == self.args.garbage_at:
            return np.zeros(5, np.float32)
        return action


def main() -> None:
    parser = argparse.ArgumentParser()
    for name in ("--stall-at", "--die-at", "--nan-at", "--garbage-at"):
        parser.add_argument(name, type=int, default=-1)
    parser.add_argument("--stall-s", type=float, default=0.0)
    args = parser.parse_args()
    serve(lambda: FaultyHandler(args), ready=lambda host, port: print(f"PORT {port}", flush=True))


if __name__ == "__main__":
    sys.exit(main())
