"""The closed-loop trial loop, on a toy simulation that honours the ``Simulation`` protocol.

The toy scores "arm raised" as a response; the real predicates are the simulator's and are
exercised in ``test_evaluate_closed_loop.py``. Here: seeds, step counts, thumbnails, policy wiring.
"""

from __future__ import annotations

import numpy as np
import pytest

from xbg.evaluate.policy import AlwaysWavePolicy, FrozenPolicy
from xbg.evaluate.report import build_report
from xbg.evaluate.rollout import EvalConfig, SeedOverlapError, check_disjoint, eval_seed, evaluate_policy
from xbg.spec.robot import ICUB_SIM

from evaluate_toy_sim import ToyObs, ToySim

CONFIG = EvalConfig(behaviours=("handwave", "handshake", "idle"), trials=3, thumbnails=2, thumbnail_px=6)


def test_frozen_policy_never_responds() -> None:
    sim = ToySim()
    results = evaluate_policy(sim, FrozenPolicy(ICUB_SIM), CONFIG, progress=False)
    assert len(results) == 9 and sim.steps == 30
    report = build_report(results, policy="frozen")
    assert report["behaviours"]["handwave"]["failures"] == {"no_response": 3}
    assert report["false_trigger_rate"]["rate"] == 0.0
    assert all(len(r.frames) == 2 and r.frames[0].shape == (6, 8, 3) for r in results)


def test_always_wave_scores_on_wave_and_triggers_on_idle() -> None:
    report = build_report(evaluate_policy(ToySim(), AlwaysWavePolicy(ICUB_SIM), CONFIG, progress=False), policy="w")
    assert report["behaviours"]["handwave"]["rate"] == 1.0
    assert report["behaviours"]["handshake"]["failures"] == {"wrong_behaviour": 3}
    assert report["false_trigger_rate"]["rate"] == 1.0


def test_always_wave_starts_at_the_measured_pose_within_limits() -> None:
    policy = AlwaysWavePolicy(ICUB_SIM)
    start = ToyObs(np.zeros((2, 2, 3), np.uint8), np.full(21, 0.1))
    policy.reset(scene=None, env=None)
    first, walk = policy.act(start)
    lo, hi = ICUB_SIM.limits_rad()
    assert np.allclose(first, np.clip(start.joint_pos_rad, lo, hi)) and not walk.any()
    for _ in range(100):
        ref, _ = policy.act(start)
        assert np.all(ref >= lo) and np.all(ref <= hi)


def test_seeds_fresh_per_trial_same_across_policies_and_disjoint() -> None:
    a, b = ToySim(), ToySim()
    evaluate_policy(a, FrozenPolicy(ICUB_SIM), CONFIG, progress=False)
    evaluate_policy(b, AlwaysWavePolicy(ICUB_SIM), CONFIG, progress=False)
    assert a.seeds == b.seeds and len(set(a.seeds)) == len(a.seeds)
    assert eval_seed("handwave", 0) != eval_seed("handshake", 0)
    check_disjoint(a.seeds, list(range(10_000)))
    with pytest.raises(SeedOverlapError):
        check_disjoint(a.seeds, [a.seeds[4]])
    with pytest.raises(ValueError, match="unknown behaviours"):
        EvalConfig(behaviours=("dance",))
