"""``evaluate_in_workers``: one process's trials, in its order; a failed or killed worker is named."""

from __future__ import annotations

import time
from dataclasses import replace
from functools import partial
from pathlib import Path

import numpy as np
import pytest

from xbg.evaluate.experiment import ExperimentConfig, run_experiment
from xbg.evaluate.policy import AlwaysWavePolicy
from xbg.evaluate.rollout import EvalConfig, evaluate_policy, trial_seeds
from xbg.evaluate.workers import WorkerError, evaluate_in_workers
from xbg.runtime.gate_config import GateConfig
from xbg.runtime.policy_spec import PolicySpec
from xbg.spec.robot import ICUB_SIM

from evaluate_tiny_checkpoint import tiny_checkpoint
from evaluate_toy_sim import SelfKillingPolicy, ToySim, broken_sim

TOY = EvalConfig(behaviours=("handwave", "idle", "handshake"), trials=3, thumbnails=2, thumbnail_px=6)
GATE = GateConfig()


def _same_trials(a: list, b: list) -> None:
    assert [t.to_json() for t in a] == [t.to_json() for t in b]
    assert all(np.array_equal(x, y) for ta, tb in zip(a, b, strict=True) for x, y in zip(ta.frames, tb.frames, strict=True))
    assert all(len(t.frames) == TOY.thumbnails for t in a)


def test_workers_return_one_processs_trials_in_its_order() -> None:
    sim = ToySim()
    alone = evaluate_policy(sim, AlwaysWavePolicy(ICUB_SIM, sim), TOY, gate=GATE, progress=False)
    split = evaluate_in_workers(ToySim, partial(AlwaysWavePolicy, ICUB_SIM), TOY, gate=GATE, workers=2, threads=None,
                                progress=False)  # fmt: skip
    _same_trials(split, alone)
    assert [(t.behaviour, t.seed) for t in split] == trial_seeds(TOY)  # behaviour by behaviour, trial by trial
    assert {t.reason for t in split} == {"success", "false_trigger", "wrong_behaviour"}  # the scores differ, so order matters


def test_a_worker_that_raises_is_named_with_its_traceback() -> None:
    with pytest.raises(WorkerError, match=r"(?s)worker \d failed; 0 of 9 trials.*the scene file is missing"):
        evaluate_in_workers(broken_sim, partial(AlwaysWavePolicy, ICUB_SIM), TOY, gate=GATE, workers=2, threads=None,
                            progress=False)  # fmt: skip


def test_a_killed_worker_stops_the_evaluation_instead_of_hanging() -> None:
    t0 = time.perf_counter()
    with pytest.raises(WorkerError, match="exited with code -9"):
        evaluate_in_workers(ToySim, SelfKillingPolicy, TOY, gate=GATE, workers=2, threads=None, progress=False)
    assert time.perf_counter() - t0 < 60


def test_run_experiment_refuses_a_given_sim_with_workers(tmp_path: Path) -> None:
    config = ExperimentConfig(baseline="always_wave", evaluation=TOY, out_dir=tmp_path, progress=False, workers=2)
    with pytest.raises(ValueError, match="no sim"):
        run_experiment(config, sim=ToySim())
    with pytest.raises(ValueError, match="workers"):
        ExperimentConfig(baseline="frozen", workers=0)


@pytest.mark.gl
@pytest.mark.slow
def test_a_checkpoint_on_the_real_simulator_scores_the_same_in_workers(tmp_path: Path) -> None:
    pytest.importorskip("mujoco")
    checkpoint = tiny_checkpoint(tmp_path / "run" / "epoch_0")
    policy = tmp_path / "policy.json"
    PolicySpec(checkpoint=checkpoint, walking_checkpoint=checkpoint, walk_start_agree=0.2).write(policy)
    evaluation = EvalConfig(behaviours=("handwave", "walk"), trials=1, thumbnails=2, thumbnail_px=8)
    config = ExperimentConfig(policy=policy, evaluation=evaluation, progress=False)  # renders at the network's 32 px
    alone = run_experiment(replace(config, out_dir=tmp_path / "alone"))
    split = run_experiment(replace(config, out_dir=tmp_path / "split", workers=2))
    assert split["trials"] == alone["trials"]
    assert split["config"]["workers"] == 2 and alone["config"]["workers"] == 1
