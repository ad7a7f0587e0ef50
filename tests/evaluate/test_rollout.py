"""The closed-loop trial loop, on a toy simulation that honours the ``Simulation`` protocol.

The toy scores "arm raised" as a response; the real predicates are the simulator's and are
exercised in ``test_closed_loop.py``. Here: seeds, step counts, thumbnails, policy wiring.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest

from xbg.evaluate.policy import AlwaysWavePolicy, FrozenPolicy
from xbg.evaluate.report import build_report
from xbg.evaluate.rollout import EvalConfig, SeedOverlapError, check_disjoint, eval_seed, evaluate_policy
from xbg.spec.robot import ICUB_SIM

SHOULDER = ICUB_SIM.joint_names.index("r_shoulder_pitch")


@dataclass
class ToyObs:
    rgb: np.ndarray
    joint_pos_rad: np.ndarray


@dataclass
class ToyOutcome:
    success: bool
    reason: str
    response_time_s: float | None


class ToySim:
    def __init__(self) -> None:
        self.env = "toy-env"
        self.q = np.zeros(ICUB_SIM.n_joints)
        self.steps = 0
        self.raised_at: int | None = None
        self.behaviour = ""
        self.seeds: list[int] = []

    def scene(self, behaviour: str, seed: int, appearance: str) -> dict[str, Any]:
        self.seeds.append(seed)
        return {"behaviour": behaviour, "seed": seed, "appearance": appearance}

    def duration_s(self, scene: Any) -> float:
        return 1.0

    def reset(self, scene: Any) -> ToyObs:
        self.q[:] = 0.1
        self.steps, self.raised_at, self.behaviour = 0, None, scene["behaviour"]
        return ToyObs(np.full((12, 16, 3), 7, np.uint8), self.q.copy())

    def step(self, joint_ref_rad: np.ndarray, walk_goal: np.ndarray) -> ToyObs:
        assert joint_ref_rad.shape == (21,) and walk_goal.shape == (3,)
        self.q = joint_ref_rad.copy()
        self.steps += 1
        if self.raised_at is None and self.q[SHOULDER] < -1.0:
            self.raised_at = self.steps
        return ToyObs(np.full((12, 16, 3), 7, np.uint8), self.q.copy())

    def score(self) -> ToyOutcome:
        responded = self.raised_at is not None
        if self.behaviour in ("idle", "passerby"):
            return ToyOutcome(not responded, "false_trigger" if responded else "success", None)
        if not responded:
            return ToyOutcome(False, "no_response", None)
        ok = self.behaviour == "handwave"
        return ToyOutcome(ok, "success" if ok else "wrong_behaviour", self.raised_at / 30)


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
