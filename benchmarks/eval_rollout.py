"""Closed-loop evaluation speed: simulated seconds per wall second of one trial.

Measured in one run, on the same scenes (handwave and idle, seeds 900000000 and 905000000):

* ``oracle``: the simulator and its scripted expert alone, rendering the head camera at
  96 px (the baseline: what a trial costs without a network);
* ``checkpoint``: the ``small`` preset (96 px, random weights: speed does not depend on them)
  through the runtime's ``PolicyRunner`` + ``SafetyGate``, one torch thread;
* ``split``: a policy file of two such networks with one frozen backbone (a joint network and
  a walking network, as the demo's policy), as evaluations run it, and as it ran before: each
  network computing the shared backbone itself, the fusion a convolution (``split_before``);
* ``ensemble``: a policy file of two such networks whose outputs are averaged
  (``EnsembleRunner``, one shared backbone), against ``checkpoint`` alone.

Both run through the robot's loop (``run_loop``) and gate, as every trial does.

The ratio says how much the network adds to a trial; ``realtime_factor`` > 1 means a trial
runs faster than the 30 Hz wall clock. The last line is one JSON object.
"""

from __future__ import annotations

import json
import os
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import torch  # noqa: E402

from _baselines import fusion_as_convolution  # noqa: E402
from xbg.dataset.stats import NormStats  # noqa: E402
from xbg.evaluate.experiment import network_policy  # noqa: E402
from xbg.evaluate.rollout import EvalConfig, eval_seed, run_trial  # noqa: E402
from xbg.evaluate.sim_adapter import OraclePolicy, SimAdapter  # noqa: E402
from xbg.model.checkpoint import save_checkpoint  # noqa: E402
from xbg.model.config import model_preset  # noqa: E402
from xbg.model.xbg_net import XBGNet  # noqa: E402
from xbg.runtime.clock import FakeClock  # noqa: E402
from xbg.runtime.gate_config import GateConfig  # noqa: E402
from xbg.runtime.policy_spec import PolicySpec  # noqa: E402
from xbg.spec.robot import ICUB_SIM  # noqa: E402

SCENES = (("handwave", eval_seed("handwave", 0)), ("idle", eval_seed("idle", 0)))


def _small_checkpoint(root: Path, seed: int = 0) -> Path:
    """A ``small`` network; every seed has seed 0's frozen backbone (as trainings have)."""
    torch.manual_seed(0)
    backbone = XBGNet(model_preset("small")).backbone.state_dict()
    torch.manual_seed(seed)
    model = XBGNet(model_preset("small"))
    model.backbone.load_state_dict(backbone)
    n = ICUB_SIM.state_dim
    stats = NormStats(names=ICUB_SIM.state_names, mean=np.zeros(n), std=np.ones(n), n_frames=1, episodes=("none",))
    return save_checkpoint(root / f"small_{seed}", model, stats=stats, spec=ICUB_SIM, epoch=0, train_episodes=[],
                           val_episodes=[], summary={})  # fmt: skip


def _measure(sim: SimAdapter, policy: object) -> dict[str, float]:
    sim_s = wall_s = 0.0
    for behaviour, seed in SCENES:
        t0 = time.perf_counter()
        result = run_trial(sim, policy, behaviour=behaviour, seed=seed, config=EvalConfig(trials=1, thumbnails=0),  # type: ignore[arg-type]
                           gate=GateConfig())
        wall_s += time.perf_counter() - t0
        sim_s += result.duration_s
    return {"sim_s": round(sim_s, 2), "wall_s": round(wall_s, 2), "realtime_factor": round(sim_s / wall_s, 3)}


def main() -> None:
    torch.set_num_threads(1)
    sim = SimAdapter(ICUB_SIM, image_size=96)
    sim.backend(sim.scene("idle", 0, "heldout"), clock=FakeClock())  # compile the world, open the GL context once
    with tempfile.TemporaryDirectory() as tmp:
        joints = _small_checkpoint(Path(tmp))
        policy = network_policy(PolicySpec(checkpoint=joints), "cpu", "icub_sim")
        oracle = _measure(sim, OraclePolicy(ICUB_SIM, sim))
        network = _measure(sim, policy)
        second = _small_checkpoint(Path(tmp), 1)
        split_spec = PolicySpec(checkpoint=joints, walking_checkpoint=second, walk_start_agree=0.2)
        split = network_policy(split_spec, "cpu", "icub_sim")
        assert split.shares_backbone  # type: ignore[attr-defined]
        split_now = _measure(sim, split)
        split.shares_backbone = False  # type: ignore[attr-defined]
        with fusion_as_convolution():
            split_before = _measure(sim, split)
        ensemble = network_policy(PolicySpec(checkpoint=joints, ensemble_checkpoints=(second,)), "cpu", "icub_sim")
        assert ensemble.shares_backbone  # type: ignore[attr-defined]
        ensemble_now = _measure(sim, ensemble)
    result = {
        "benchmark": "eval_rollout",
        "torch_threads": 1,
        "image_px": 96,
        "oracle": oracle,
        "checkpoint_small": network,
        "checkpoint_over_oracle_wall": round(network["wall_s"] / oracle["wall_s"], 3),
        "split": split_now,
        "split_before": split_before,
        "split_speedup": round(split_before["wall_s"] / split_now["wall_s"], 3),
        "ensemble": ensemble_now,
        "ensemble_over_checkpoint_wall": round(ensemble_now["wall_s"] / network["wall_s"], 3),
    }
    print(json.dumps(result))


if __name__ == "__main__":
    main()
