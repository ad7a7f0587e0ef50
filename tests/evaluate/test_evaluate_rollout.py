"""Closed-loop trials, on a toy simulation that honours the ``Simulation`` protocol.

The toy scores "arm raised" as a response; the real predicates are the simulator's and are
exercised in ``test_evaluate_closed_loop.py``. Here: seeds, step counts, thumbnails, policy
wiring, and that a trial is the robot's loop (same gate, same commands).
"""

from __future__ import annotations

import numpy as np
import pytest

from xbg.evaluate.policy import AlwaysWavePolicy, FrozenPolicy
from xbg.evaluate.report import build_report
from xbg.evaluate.rollout import EvalConfig, SeedOverlapError, check_disjoint, drive, eval_seed, evaluate_policy
from xbg.runtime.clock import FakeClock
from xbg.runtime.gate import SafetyGate
from xbg.runtime.gate_config import GateConfig
from xbg.runtime.loop import LoopConfig, run_loop
from xbg.spec.control import RunnerFrame
from xbg.spec.robot import ICUB_SIM

from evaluate_toy_sim import ToySim

GATE = GateConfig()

CONFIG = EvalConfig(behaviours=("handwave", "handshake", "idle"), trials=3, thumbnails=2, thumbnail_px=6)


def test_frozen_policy_never_responds() -> None:
    sim = ToySim()
    results = evaluate_policy(sim, FrozenPolicy(ICUB_SIM), CONFIG, gate=GATE, progress=False)
    assert len(results) == 9 and sim.steps == 90  # 3 s at 30 Hz
    report = build_report(results, policy="frozen")
    assert report["behaviours"]["handwave"]["failures"] == {"no_response": 3}
    assert report["false_trigger_rate"]["rate"] == 0.0
    assert all(len(r.frames) == 2 and r.frames[0].shape == (6, 8, 3) for r in results)


def test_always_wave_scores_on_wave_and_triggers_on_idle() -> None:
    sim = ToySim()
    report = build_report(evaluate_policy(sim, AlwaysWavePolicy(ICUB_SIM, sim), CONFIG, gate=GATE, progress=False),
                          policy="w")
    assert report["behaviours"]["handwave"]["rate"] == 1.0
    assert report["behaviours"]["handshake"]["failures"] == {"wrong_behaviour": 3}
    assert report["false_trigger_rate"]["rate"] == 1.0


def test_always_wave_starts_at_the_measured_pose_within_limits() -> None:
    policy = AlwaysWavePolicy(ICUB_SIM)  # no simulator: it waves from the start
    policy.reset()
    q = np.full(21, 0.1)

    def frame(t_s: float) -> RunnerFrame:
        return RunnerFrame(time_s=t_s, rgb=np.zeros((2, 2, 3), np.uint8), depth_mm=np.zeros((2, 2), np.uint16),
                           motor_current=np.zeros(8), joint_pos_rad=q, walk_goal=np.zeros(3))  # fmt: skip

    first = policy.infer(frame(0.0))
    lo, hi = ICUB_SIM.limits_rad()
    assert np.allclose(first[:21], np.clip(q, lo, hi)) and not first[21:].any()
    for k in range(100):
        ref = policy.infer(frame(k / 30))[:21]
        assert np.all(ref >= lo) and np.all(ref <= hi)


def test_a_trial_is_the_robot_loop_with_the_same_gate() -> None:
    """``drive`` runs ``run_loop`` over the simulator's backend: the commands it sends equal those
    of the loop called directly on the same scene (one tick per frame, the reset frame first)."""
    sim = ToySim()
    scene = sim.scene("handwave", 1, "heldout")
    via_trial: list[np.ndarray] = []
    report = drive(sim, AlwaysWavePolicy(ICUB_SIM, sim), scene, gate=GATE,
                   on_tick=lambda t: via_trial.append(np.concatenate([t.command.joint_ref_rad, t.command.walk_goal])))
    direct: list[np.ndarray] = []
    clock = FakeClock()
    policy = AlwaysWavePolicy(ICUB_SIM, sim)
    backend = sim.backend(scene, clock=clock)
    policy.reset()
    run_loop(backend, policy, SafetyGate(ICUB_SIM, GATE), clock=clock, config=LoopConfig(max_ticks=91, guard_deadline_s=None),
             status=lambda _: None, on_tick=lambda t: direct.append(np.concatenate([t.command.joint_ref_rad, t.command.walk_goal])))
    assert report.ticks == 91 == len(via_trial) and sim.steps == 90  # 90 steps: the last command falls after the end
    np.testing.assert_array_equal(np.stack(via_trial), np.stack(direct))
    assert report.counters.get("step_cap", 0) > 0, "the wave's raise was not step-capped by the gate"
    assert np.ptp(np.stack(via_trial)[:, ICUB_SIM.joint_names.index("r_shoulder_yaw")]) > 0.1  # it waved


def test_seeds_fresh_per_trial_same_across_policies_and_disjoint() -> None:
    a, b = ToySim(), ToySim()
    evaluate_policy(a, FrozenPolicy(ICUB_SIM), CONFIG, gate=GATE, progress=False)
    evaluate_policy(b, AlwaysWavePolicy(ICUB_SIM, b), CONFIG, gate=GATE, progress=False)
    assert a.seeds == b.seeds and len(set(a.seeds)) == len(a.seeds)
    assert eval_seed("handwave", 0) != eval_seed("handshake", 0)
    check_disjoint(a.seeds, list(range(10_000)))
    with pytest.raises(SeedOverlapError):
        check_disjoint(a.seeds, [a.seeds[4]])
    with pytest.raises(ValueError, match="unknown behaviours"):
        EvalConfig(behaviours=("dance",))
