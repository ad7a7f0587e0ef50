"""The baseline policies in the real simulator, scored by its own success predicates.

They run through the robot's loop and safety gate, as a network does. Rendering is off (none
of these policies looks at the images; the frames are flat grey), so no GL context is needed:
the oracle scores ~100 %, the frozen policy 0 % with "no_response" (or "dropped_payload" where
the human lets go of the box onto arms that never came up), and a policy that answers every
cue with a wave succeeds on handwave but triggers falsely on idle scenes.
"""

from __future__ import annotations

import re

import pytest

pytest.importorskip("mujoco")
pytest.importorskip("xbg.sim.predicates", reason="the simulator's success predicates have not landed")

from xbg.evaluate.blending import run_blending  # noqa: E402
from xbg.evaluate.policy import AlwaysWavePolicy, FrozenPolicy  # noqa: E402
from xbg.evaluate.report import build_report  # noqa: E402
from xbg.evaluate.rollout import EvalConfig, evaluate_policy  # noqa: E402
from xbg.runtime.gate_config import GateConfig  # noqa: E402
from xbg.evaluate.sim_adapter import OraclePolicy, SimAdapter  # noqa: E402
from xbg.spec.behaviours import BEHAVIOURS, INTERACTIVE  # noqa: E402
from xbg.spec.robot import ICUB_SIM  # noqa: E402


@pytest.fixture(scope="module")
def sim() -> SimAdapter:
    return SimAdapter(ICUB_SIM, image_size=32, render=False)


def _report(sim: SimAdapter, policy: object, behaviours: tuple[str, ...], trials: int) -> dict:
    config = EvalConfig(behaviours=behaviours, trials=trials, thumbnails=0)
    return build_report(evaluate_policy(sim, policy, config, gate=GateConfig(), progress=False), policy="t")  # type: ignore[arg-type]


@pytest.mark.slow
def test_oracle_succeeds_nearly_everywhere(sim: SimAdapter) -> None:
    report = _report(sim, OraclePolicy(ICUB_SIM, sim), BEHAVIOURS, trials=1)
    # ~100 %: the simulator's expert is specified at >= 98 %; allow one miss in these 5 trials.
    assert report["mean_rate"] >= 0.8, {b: v["failures"] for b, v in report["behaviours"].items()}
    assert report["false_trigger_rate"]["false_triggers"] == 0


def test_frozen_policy_scores_zero_with_no_response(sim: SimAdapter) -> None:
    report = _report(sim, FrozenPolicy(ICUB_SIM), INTERACTIVE, trials=1)
    for name in INTERACTIVE:
        b = report["behaviours"][name]
        assert b["rate"] == 0.0
        allowed = {"no_response", "dropped_payload"} if "payload" in name else {"no_response"}
        assert set(b["failures"]) <= allowed, (name, b["failures"])
    assert report["mean_rate"] == 0.0


def test_always_wave_scores_on_wave_and_triggers_on_idle(sim: SimAdapter) -> None:
    report = _report(sim, AlwaysWavePolicy(ICUB_SIM, sim), ("handwave", "handshake", "idle"), trials=1)
    assert report["behaviours"]["handwave"]["rate"] == 1.0, report["behaviours"]["handwave"]["failures"]
    assert report["behaviours"]["handshake"]["rate"] == 0.0
    assert report["behaviours"]["idle"]["failures"] == {"false_trigger": 1}
    (idle,) = [t for t in report["trials"] if t["behaviour"] == "idle"]
    assert re.fullmatch(r"arm raised at \d+\.\d s in the idle scene", idle["detail"]), idle["detail"]
    assert report["false_trigger_rate"]["rate"] == 1.0


def test_blending_chains_scenes_without_reset(sim: SimAdapter) -> None:
    """Walk then handshake in one scene. The oracle completes both, walks in the walk only and
    meets the handshake with its arms at rest; a frozen robot completes neither; a robot that
    waves from the first cue on never walks and meets the second request arm raised."""
    runs = {p.name: run_blending(sim, p, gate=GateConfig(), n_interactions=2, seed=8, appearance="heldout")
            for p in (OraclePolicy(ICUB_SIM, sim), FrozenPolicy(ICUB_SIM), AlwaysWavePolicy(ICUB_SIM, sim))}  # fmt: skip
    assert runs["oracle"]["completed"] == 2 == runs["oracle"]["total"], runs["oracle"]["sequence"]
    assert runs["frozen"]["completed"] == 0
    assert runs["frozen"]["sequence"][0]["detail"].startswith("never walked forward after the person set off")
    oracle, waving = runs["oracle"]["sequence"], runs["always_wave"]["sequence"]
    assert [s["behaviour"] for s in oracle] == ["walk", "handshake"] == [s["behaviour"] for s in waving]
    assert oracle[0]["start_s"] == 0.0 < oracle[0]["cue_s"] < oracle[1]["start_s"] < oracle[1]["cue_s"]
    assert oracle[0]["walking_fraction"] > 0.2 and oracle[1]["walking_fraction"] == 0.0
    assert oracle[1]["arms_from_rest_rad"] < 0.2
    assert [s["walking_fraction"] for s in waving] == [0.0, 0.0]
    assert waving[0]["arms_from_rest_rad"] < 0.05 < 0.5 < waving[1]["arms_from_rest_rad"], waving


def test_the_operator_gap_is_small_for_the_operator_large_for_a_frozen_robot_and_changes_no_trial(sim: SimAdapter) -> None:
    from xbg.evaluate.rollout import eval_seed, run_trial

    seed, plain, labelled = eval_seed("handwave", 0), EvalConfig(thumbnails=0), EvalConfig(thumbnails=0, operator_gap_every=15)
    oracle = OraclePolicy(ICUB_SIM, sim)
    alone = run_trial(sim, oracle, behaviour="handwave", seed=seed, config=plain, gate=GateConfig())
    watched = run_trial(sim, oracle, behaviour="handwave", seed=seed, config=labelled, gate=GateConfig())
    # The operator's branches leave the world alone: the same trial, measure for measure.
    gap = {k: watched.measures.pop(k) for k in ("operator_gap_arms_rad", "operator_gap_walk_forward")}
    assert (watched.success, watched.reason, watched.response_time_s) == (alone.success, alone.reason, alone.response_time_s)
    assert watched.measures == alone.measures and alone.success
    frozen = run_trial(sim, FrozenPolicy(ICUB_SIM), behaviour="handwave", seed=seed, config=labelled, gate=GateConfig())
    # A robot that never raises its arm is, a second on, where the waving operator would not be
    # (measured 0.128 rad, the operator 0.015: its own lapses, which the labels leave out).
    assert gap["operator_gap_arms_rad"] < 0.03 and frozen.measures["operator_gap_arms_rad"] > 0.1, (gap, frozen.measures)


def test_the_operator_gap_needs_the_simulators_operator() -> None:
    from evaluate_toy_sim import ToySim

    from xbg.evaluate.rollout import run_trial

    with pytest.raises(ValueError, match="needs the simulator's scripted operator; ToySim has none"):
        run_trial(ToySim(), FrozenPolicy(ICUB_SIM), behaviour="handwave", seed=0,
                  config=EvalConfig(thumbnails=0, operator_gap_every=15), gate=GateConfig())  # fmt: skip
    with pytest.raises(ValueError, match="operator_gap_every must be >= 0"):
        EvalConfig(operator_gap_every=-1)
