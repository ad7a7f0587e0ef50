"""A checkpoint drives the simulated robot through the runtime's runner and safety gate."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("mujoco")
pytest.importorskip("xbg.sim.predicates", reason="the simulator's success predicates have not landed")

from xbg.evaluate.checkpoint_policy import CheckpointPolicy  # noqa: E402
from xbg.evaluate.rollout import EvalConfig, run_trial  # noqa: E402
from xbg.evaluate.sim_adapter import SimAdapter  # noqa: E402
from xbg.sim.env import rest_pose_rad  # noqa: E402
from xbg.spec.robot import ICUB_SIM  # noqa: E402

from evaluate_tiny_checkpoint import tiny_checkpoint  # noqa: E402
from evaluate_torch_threads import one_torch_thread  # noqa: E402, F401


def _rendering_sim() -> SimAdapter:
    """A rendering simulator (the gate rejects all-black frames), or skip without GL."""
    sim = SimAdapter(ICUB_SIM, image_size=32, render=True)
    try:
        sim.reset(sim.scene("idle", 0, "heldout"))
    except Exception as exc:  # no EGL/OSMesa context on this machine
        pytest.skip(f"no OpenGL context: {exc}")
    return sim


@pytest.mark.gl
@pytest.mark.usefixtures("one_torch_thread")
def test_checkpoint_policy_runs_closed_loop_inside_the_gate(tmp_path: Path) -> None:
    policy = CheckpointPolicy(tiny_checkpoint(tmp_path / "ck", rest_rad=rest_pose_rad(ICUB_SIM)), ICUB_SIM)
    sim = _rendering_sim()
    seen: list[tuple[np.ndarray, np.ndarray]] = []
    act = policy.act

    def spy(obs: object) -> tuple[np.ndarray, np.ndarray]:
        q, w = act(obs)
        seen.append((np.array(q), np.array(w)))
        return q, w

    policy.act = spy  # type: ignore[method-assign]
    result = run_trial(sim, policy, behaviour="idle", seed=123, config=EvalConfig(trials=1, thumbnails=0))
    assert result.policy == "ck" and result.reason in ("success", "false_trigger")
    q = np.stack([s[0] for s in seen])
    lo, hi = ICUB_SIM.limits_rad()
    assert np.all(np.isfinite(q)) and np.all(q >= lo - 1e-9) and np.all(q <= hi + 1e-9)
    # Warm-up: the first 45 ticks HOLD at the measured start pose, then the network acts,
    # each tick moving no more than the gate's step cap.
    assert np.allclose(q[:45], q[0])
    cap = policy.gate.config.vel_fraction * np.asarray(ICUB_SIM.vel_max_rad_s) * policy.gate.config.dt_s
    assert np.all(np.abs(np.diff(q, axis=0)) <= cap + 1e-9)
    assert not np.allclose(q[45:], q[0]) and policy.gate.mode == "ACTIVE"


@pytest.mark.gl
@pytest.mark.usefixtures("one_torch_thread")
def test_a_checkpoint_with_a_behaviour_head_reports_what_it_read(tmp_path: Path) -> None:
    from xbg.evaluate.belief import trace_arrays
    from xbg.spec.behaviours import BEHAVIOURS

    ck = tiny_checkpoint(tmp_path / "ck", rest_rad=rest_pose_rad(ICUB_SIM), behaviour_classes=len(BEHAVIOURS))
    sim = _rendering_sim()
    result = run_trial(sim, CheckpointPolicy(ck, ICUB_SIM), behaviour="idle", seed=123,
                       config=EvalConfig(trials=1, thumbnails=0))  # fmt: skip
    assert result.belief is not None and result.belief["read_as"] in BEHAVIOURS
    cue_s = sim.scene("idle", 123, "heldout").segments[0].cue_s
    assert 0 < cue_s < result.duration_s and result.belief["read_from_s"] == round(cue_s, 3)
    times, p = trace_arrays(result.belief)
    # One reading per 0.1 s from the first frame on (the head needs no warm-up).
    assert times[0] == 0.0 and len(times) == round(result.duration_s * 10)
    np.testing.assert_allclose(np.diff(times), 0.1, atol=2e-3)
    np.testing.assert_allclose(p.sum(axis=1), 1.0, atol=0.04)


def test_ensemble_names_tell_members_with_equal_names_apart() -> None:
    from xbg.evaluate.checkpoint_policy import ensemble_name

    assert ensemble_name([Path("/x/m0/run/epoch_4"), Path("/x/m1/run/epoch_4")]) == "ensemble(m0/run/epoch_4+m1/run/epoch_4)"
    assert ensemble_name([Path("/o/run/average"), Path("/o/run_1/average")]) == "ensemble(run/average+run_1/average)"
    assert ensemble_name([Path("/r/run/epoch_3"), Path("/r/run/epoch_4")]) == "ensemble(run/epoch_3+run/epoch_4)"


def test_walk_filters_reach_the_policy_gate(tmp_path: Path) -> None:
    """``--walk-start-s`` / ``--walk-start-threshold`` / ``--walk-deadband-on`` (eval and run)
    set the gate's walking filters: by default the rule off (0 s; 0.3 once on) and the dead-band on the command."""
    from xbg.cli.main import build_parser
    from xbg.cli.run import gate_config

    ck = tiny_checkpoint(tmp_path / "ck", rest_rad=rest_pose_rad(ICUB_SIM))
    cases = ((["eval"], 0, 0.3, "command"), (["eval", "--walk-start-s", "0.4"], 12, 0.3, "command"), (["run"], 0, 0.3, "command"),
             (["run", "--walk-start-s", "0.2", "--walk-start-threshold", "0.2"], 6, 0.2, "command"),
             (["eval", "--walk-start-s", "0.4", "--walk-start-threshold", "0.25", "--walk-deadband-on", "value"], 12, 0.25, "value"),
             (["run", "--walk-deadband-on", "value"], 0, 0.3, "value"))  # fmt: skip
    for argv, cycles, threshold, deadband_on in cases:
        args = build_parser().parse_args([*argv, "--checkpoint", str(ck)])
        policy = CheckpointPolicy(ck, ICUB_SIM, gate=gate_config(args))
        policy.reset(scene=None, env=None)
        config = policy.gate.config
        assert (config.walk_start_cycles, config.walk_start_threshold, config.walk_deadband_on) == (cycles, threshold, deadband_on), argv
