"""A network drives the simulated robot through the robot's own loop, runner and safety gate,
and an evaluation trial sends exactly what ``xbg run --policy FILE --backend sim`` sends."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("mujoco")

from xbg.evaluate.experiment import network_policy  # noqa: E402
from xbg.evaluate.rollout import EvalConfig, drive, run_trial  # noqa: E402
from xbg.evaluate.sim_adapter import SimAdapter  # noqa: E402
from xbg.runtime.gate_config import GateConfig  # noqa: E402
from xbg.runtime.loop import LoopConfig  # noqa: E402
from xbg.runtime.policy_spec import PolicySpec  # noqa: E402
from xbg.runtime.session import SessionConfig, run_session  # noqa: E402
from xbg.sim.env import rest_pose_rad  # noqa: E402
from xbg.spec.limits import step_cap_rad  # noqa: E402
from xbg.spec.robot import ICUB_SIM  # noqa: E402

from evaluate_tiny_checkpoint import tiny_checkpoint  # noqa: E402
from evaluate_torch_threads import one_torch_thread  # noqa: E402, F401

pytestmark = [pytest.mark.gl, pytest.mark.usefixtures("one_torch_thread")]


def _rendering_sim(depth_model: str = "exact") -> SimAdapter:
    """A rendering simulator, or skip without GL."""
    from xbg.runtime.clock import FakeClock

    sim = SimAdapter(ICUB_SIM, image_size=32, render=True, depth_model=depth_model)
    try:
        sim.backend(sim.scene("idle", 0, "heldout"), clock=FakeClock())
    except Exception as exc:  # no EGL/OSMesa context on this machine
        pytest.skip(f"no OpenGL context: {exc}")
    return sim


def _command(tick: object) -> np.ndarray:
    cmd = tick.command  # type: ignore[attr-defined]
    return np.concatenate([cmd.joint_ref_rad, cmd.walk_goal])


def _mode(tick: object) -> str:
    return tick.command.mode  # type: ignore[attr-defined]


def test_a_network_runs_closed_loop_inside_the_gate(tmp_path: Path) -> None:
    spec = PolicySpec(checkpoint=tiny_checkpoint(tmp_path / "run" / "ck", rest_rad=rest_pose_rad(ICUB_SIM)))
    sim = _rendering_sim()
    sent: list[np.ndarray] = []
    report = drive(sim, network_policy(spec, "cpu", "icub_sim"), sim.scene("idle", 123, "heldout"), gate=spec.gate,
                   on_tick=lambda t: sent.append(_command(t)))  # fmt: skip
    q = np.stack(sent)[:, : ICUB_SIM.n_joints]
    lo, hi = ICUB_SIM.limits_rad()
    assert np.all(np.isfinite(q)) and np.all(q >= lo - 1e-9) and np.all(q <= hi + 1e-9)
    # Warm-up: the first 46 ticks (45 frames of history) HOLD at the measured start pose, then
    # the network acts, each tick moving no more than the gate's step cap.
    assert np.allclose(q[:46], q[0]) and not np.allclose(q[46:], q[0])
    assert np.all(np.abs(np.diff(q, axis=0)) <= step_cap_rad(ICUB_SIM.vel_max_rad_s) + 1e-9)
    assert report.modes.get("ACTIVE", 0) > 0 and report.modes.get("HOLD", 0) >= 45


def test_a_network_with_a_behaviour_head_reports_what_it_read(tmp_path: Path) -> None:
    from xbg.evaluate.belief import trace_arrays
    from xbg.spec.behaviours import BEHAVIOURS

    ck = tiny_checkpoint(tmp_path / "run" / "ck", rest_rad=rest_pose_rad(ICUB_SIM), behaviour_classes=len(BEHAVIOURS))
    sim = _rendering_sim()
    result = run_trial(sim, network_policy(PolicySpec(checkpoint=ck), "cpu", "icub_sim"), behaviour="idle", seed=123,
                       config=EvalConfig(trials=1, thumbnails=0), gate=GateConfig())  # fmt: skip
    assert result.policy == "run/ck"
    assert result.belief is not None and result.belief["read_as"] in BEHAVIOURS
    cue_s = sim.scene("idle", 123, "heldout").segments[0].cue_s
    assert 0 < cue_s < result.duration_s and result.belief["read_from_s"] == round(cue_s, 3)
    times, p = trace_arrays(result.belief)
    # One reading per 0.1 s from the first frame on (the head needs no warm-up).
    assert times[0] == 0.0 and len(times) == round(result.duration_s * 10) + 1
    np.testing.assert_allclose(np.diff(times), 0.1, atol=2e-3)
    np.testing.assert_allclose(p.sum(axis=1), 1.0, atol=0.04)


@pytest.mark.slow
def test_an_evaluation_trial_sends_what_xbg_run_sends_on_the_same_scene(tmp_path: Path) -> None:
    """The property that makes a success rate a measurement of the robot: same policy file,
    same scene seed -> the same commands from ``xbg eval`` (a trial) and ``xbg run --backend
    sim`` (a session), tick by tick. A network with a walking network and the walk-start
    agreement, so every part of the policy file is exercised, trained on RealSense-like depth,
    which both the trial and the session render."""
    joints = tiny_checkpoint(tmp_path / "run" / "epoch_0", rest_rad=rest_pose_rad(ICUB_SIM), depth_models=["realsense"])
    walking = tiny_checkpoint(tmp_path / "run_walking" / "epoch_0", rest_rad=rest_pose_rad(ICUB_SIM), seed=1)
    policy_file = tmp_path / "policy.json"
    spec = PolicySpec(checkpoint=joints, walking_checkpoint=walking, walk_start_agree=0.2)
    spec.write(policy_file)
    behaviour, seed, appearance = "walk", 77, "heldout"
    sim = _rendering_sim("realsense")
    scene = sim.scene(behaviour, seed, appearance)
    from xbg.runtime.policy_spec import load_policy

    loaded = load_policy(policy_file).spec
    evaluated: list[tuple[str, np.ndarray]] = []
    report = drive(sim, network_policy(loaded, "cpu", "icub_sim"), scene, gate=loaded.gate,
                   on_tick=lambda t: evaluated.append((_mode(t), _command(t))), ticks=150)  # fmt: skip
    deployed: list[tuple[str, np.ndarray]] = []
    session = SessionConfig(policy=policy_file, backend="sim", behaviour=behaviour, seed=seed, appearance=appearance,
                            loop=LoopConfig(max_ticks=150), torch_threads=None)  # fmt: skip
    lines: list[str] = []
    run = run_session(session, status=lines.append, on_tick=lambda t: deployed.append((_mode(t), _command(t))))
    assert any(line.startswith("network: fp32, channels-last") for line in lines)  # says what it computes with
    assert "simulated depth: realsense" in lines
    assert report.ticks == run.ticks == 150 and [m for m, _ in evaluated] == [m for m, _ in deployed]  # tick by tick
    assert report.modes.get("ACTIVE", 0) > 50
    # Equal to float rounding: run alone, and on the demo's own policy over 1,668 ticks, the two
    # are bit-identical; late in a long test session they were seen to differ by up to 2.4e-6
    # rad (the two networks are built and the world compiled anew, and some earlier test leaves
    # a numerics setting behind), far below the gate's 0.035 rad step cap.
    np.testing.assert_allclose(np.stack([c for _, c in evaluated]), np.stack([c for _, c in deployed]), rtol=0, atol=1e-5)
