"""What recording costs the 30 Hz loop: rate and overruns of ``run_loop`` on the real clock
with no recorder (the baseline), a recorder on a working disk, on a full disk (every append
from the 30th on raises ENOSPC) and on a slow disk (each append takes 80 ms, more than a
tick), measured in the same run, one after another.

The loop drives the ``small`` network (random weights, 96 px) through ``PolicyRunner``, the
safety gate and a synthetic robot whose camera and joints answer at once, so what differs
between the arms is the recorder alone. The last line is one JSON object.

    python benchmarks/recorder_full_disk.py [--seconds 8]
"""

from __future__ import annotations

import argparse
import errno
import json
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from xbg.dataset.stats import NormStats
from xbg.model.config import model_preset
from xbg.model.xbg_net import XBGNet
from xbg.runtime.clock import MonotonicClock
from xbg.runtime.gate import SafetyGate
from xbg.runtime.loop import LoopConfig, run_loop
from xbg.runtime.recorder import SessionRecorder
from xbg.runtime.runner import PolicyRunner
from xbg.spec.control import Observation
from xbg.spec.robot import ICUB_SIM


class SyntheticRobot:
    """A ``Backend`` that answers at once: a moving 96 px RGB-D frame, joints at rest."""

    def __init__(self, clock: MonotonicClock) -> None:
        self.clock = clock
        self.spec = ICUB_SIM
        self.k = 0
        self.joints = np.clip(np.zeros(ICUB_SIM.n_joints), *ICUB_SIM.limits_rad())

    def read(self) -> Observation:
        self.k += 1
        t = self.clock.now_s()
        rgb = np.full((96, 96, 3), self.k % 255, np.uint8)
        depth = np.full((96, 96), 1500 + self.k % 500, np.uint16)
        return Observation(rgb=rgb, depth_mm=depth, camera_stamp_s=t, depth_stamp_s=t, joint_pos_rad=self.joints.copy(),
                           motor_current=np.zeros(ICUB_SIM.n_currents), joint_stamp_s=t)  # fmt: skip

    def send(self, joint_ref_rad: np.ndarray, walk_goal: np.ndarray) -> None:
        pass

    def close(self) -> None:
        pass


def _runner() -> PolicyRunner:
    torch.manual_seed(0)
    model = XBGNet(model_preset("small")).eval()
    stats = NormStats(names=ICUB_SIM.state_names, mean=np.zeros(ICUB_SIM.state_dim), std=np.ones(ICUB_SIM.state_dim),
                      n_frames=1, episodes=("synthetic",))  # fmt: skip
    return PolicyRunner(model, stats, ICUB_SIM)


def _run(seconds: float, recorder: SessionRecorder | None) -> dict[str, Any]:
    clock = MonotonicClock()
    report = run_loop(SyntheticRobot(clock), _runner(), SafetyGate(ICUB_SIM), clock=clock,
                      config=LoopConfig(duration_s=seconds, status_every_s=1e9), recorder=recorder, status=lambda _: None)  # fmt: skip
    return {"rate_hz": round(report.timing.get("rate_hz", 0.0), 2), "overruns": int(report.timing["overruns"]),
            "ticks": report.ticks, "recording_error": report.recording_error,
            "frames_dropped": report.counters.get("recording_frames_dropped", 0)}  # fmt: skip


def _recorder(root: Path, name: str, *, fail_after: int | None = None, delay_s: float = 0.0) -> SessionRecorder:
    rec = SessionRecorder(root, name, spec=ICUB_SIM, image_size=96)
    append, calls = rec.writer.append, [0]

    def disk(**row: Any) -> None:
        calls[0] += 1
        if fail_after is not None and calls[0] > fail_after:
            raise OSError(errno.ENOSPC, "No space left on device")
        time.sleep(delay_s)
        append(**row)

    rec.writer.append = disk  # type: ignore[method-assign]
    return rec


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=8.0)
    args = parser.parse_args()
    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        arms = {
            "none_baseline": _run(args.seconds, None),
            "working_disk": _run(args.seconds, _recorder(root, "working")),
            "full_disk": _run(args.seconds, _recorder(root, "full", fail_after=30)),
            "slow_disk": _run(args.seconds, _recorder(root, "slow", delay_s=0.08)),
        }
    for name, arm in arms.items():
        print(f"{name}: {arm['rate_hz']} Hz, {arm['overruns']} overruns in {arm['ticks']} ticks, "
              f"{arm['frames_dropped']} frames dropped, error {arm['recording_error']}")  # fmt: skip
    base = arms["none_baseline"]
    print(json.dumps({"benchmark": "recorder_full_disk", "seconds": args.seconds, **arms,
                      "rate_ratio_full_over_none": round(arms["full_disk"]["rate_hz"] / max(base["rate_hz"], 1e-9), 3),
                      "rate_ratio_slow_over_none": round(arms["slow_disk"]["rate_hz"] / max(base["rate_hz"], 1e-9), 3),
                      "extra_overruns_full": arms["full_disk"]["overruns"] - base["overruns"],
                      "extra_overruns_slow": arms["slow_disk"]["overruns"] - base["overruns"]}))  # fmt: skip


if __name__ == "__main__":
    main()
