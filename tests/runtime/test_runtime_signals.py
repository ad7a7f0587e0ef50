"""R-14 / FI-26: SIGINT and SIGTERM stop a running loop cleanly, in a real subprocess.

Pass criteria: exit code 0, the last command sent has walking goal 0 and the last safe joint
targets, the recording is finalised and readable. The parent waits for the child's own
"READY" line, so no sleep decides the outcome (the timeouts only bound a hung child).
The child's stderr goes to a file: a pipe nobody reads fills up (64 KiB of tick-overrun
warnings on a busy CPU) and blocks the child mid-write, and the test with it.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import threading
from pathlib import Path

import pytest

from rt_helpers import SPEC, tiny_model, tiny_stats
from xbg.dataset.reader import Dataset
from xbg.model.checkpoint import save_checkpoint

HERE = Path(__file__).parent
ROOT = HERE.parent.parent

CHILD = textwrap.dedent(
    """
    import json, sys
    sys.path.insert(0, {here!r})
    import numpy as np
    from rt_fakes import FakeRobot
    from xbg.runtime.clock import MonotonicClock
    from xbg.runtime.gate import SafetyGate
    from xbg.runtime.loop import LoopConfig, run_loop
    from xbg.runtime.recorder import SessionRecorder
    from xbg.runtime.runner import PolicyRunner
    from xbg.runtime.stop import StopFlag, stop_on_signals
    from xbg.spec.robot import ICUB_SIM

    clock = MonotonicClock()
    robot = FakeRobot(clock)
    runner = PolicyRunner.from_checkpoint({ckpt!r}, spec=ICUB_SIM)
    recorder = SessionRecorder({ds!r}, "session", spec=ICUB_SIM, image_size=runner.image_size)
    ticks = []

    def on_tick(tick):
        ticks.append(None if tick.command is None else tick.command.mode)
        if len(ticks) == 50:
            print("READY", flush=True)

    flag = StopFlag()
    with stop_on_signals(flag):
        report = run_loop(robot, runner, SafetyGate(ICUB_SIM), clock=clock, stop=flag, recorder=recorder,
                          config=LoopConfig(max_ticks=100000), status=lambda s: None, on_tick=on_tick)
    last_tick, last_q, last_walk = robot.sent[-1]
    print(json.dumps({{"stop": report.stop_reason, "episode": report.episode, "last_walk": last_walk.tolist(),
                      "last_q_matches": bool(np.allclose(last_q, robot.sent[-2][1])), "ticks": report.ticks}}))
    """
)


START_TIMEOUT_S = 300.0
"""A child that has not printed what the test waits for by then is killed (a failure, not a hang)."""


def _start(cmd: list[str], tmp_path: Path, env: dict[str, str]) -> tuple[subprocess.Popen[str], Path, threading.Timer]:
    """The child, its stderr file, and the watchdog that kills it after ``START_TIMEOUT_S``."""
    err_path = tmp_path / "stderr.txt"
    with err_path.open("w") as err:
        child = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=err, text=True, cwd=ROOT, env=env)
    watchdog = threading.Timer(START_TIMEOUT_S, child.kill)
    watchdog.start()
    return child, err_path, watchdog


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("ckpt") / "tiny"
    return save_checkpoint(path, tiny_model(variant="depth"), stats=tiny_stats(), spec=SPEC, epoch=0,
                           train_episodes=["a"], val_episodes=["b"], summary={})


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_signal_stops_loop_with_zero_walk_and_finalised_recording(sig: signal.Signals, checkpoint: Path, tmp_path: Path) -> None:
    script = tmp_path / "child.py"
    script.write_text(CHILD.format(here=str(HERE), ckpt=str(checkpoint), ds=str(tmp_path / "ds")))
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    child, err_path, watchdog = _start([sys.executable, str(script)], tmp_path, env)
    try:
        assert child.stdout is not None
        line = child.stdout.readline()
        watchdog.cancel()
        assert line.strip() == "READY", f"child did not start: {line!r} {err_path.read_text()[-800:]}"
        child.send_signal(sig)
        out, _ = child.communicate(timeout=60)
    finally:
        watchdog.cancel()
        if child.poll() is None:
            child.kill()
    assert child.returncode == 0, err_path.read_text()[-2000:]
    result = json.loads(out.strip().splitlines()[-1])
    assert result["stop"] == sig.name
    assert result["last_walk"] == [0.0, 0.0, 0.0] and result["last_q_matches"]
    ep = Dataset(tmp_path / "ds").episode("session")
    assert ep.n_frames >= 1 and ep.meta["stop_reason"] == sig.name


@pytest.mark.gl
@pytest.mark.slow
def test_xbg_run_sim_stops_on_sigterm(checkpoint: Path, tmp_path: Path) -> None:
    """The real command line on the simulator with a policy file written by ``xbg policy`` (the
    walking values from a walking network): runs past warm-up, then SIGTERM -> exit 0, and the
    recording names the policy by its sha256."""
    pytest.importorskip("mujoco")
    from xbg.runtime.policy_spec import load_policy

    env = {**os.environ, "OMP_NUM_THREADS": "1", "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    policy = tmp_path / "policy.json"
    made = subprocess.run([sys.executable, "-m", "xbg.cli.main", "policy", "--checkpoint", str(checkpoint),
                           "--walking-checkpoint", str(checkpoint), "--walk-start-agree", "0.2", "--out", str(policy)],
                          capture_output=True, text=True, env=env, timeout=120)  # fmt: skip
    assert made.returncode == 0, made.stdout + made.stderr
    cmd = [sys.executable, "-m", "xbg.cli.main", "run", "--policy", str(policy), "--backend", "sim",
           "--record", str(tmp_path / "ds"), "--episode-id", "cli", "--status-every-s", "0.25"]
    child, err_path, watchdog = _start(cmd, tmp_path, env)
    try:
        assert child.stdout is not None
        seen = []
        for line in child.stdout:  # ends at EOF: the child exited, or the watchdog killed it
            seen.append(line)
            if "mode=ACTIVE" in line:
                break
        else:
            err = err_path.read_text()
            if "renderer" in err or "GL" in err:
                pytest.skip(f"no GL context: {err[-300:]}")
            pytest.fail(f"never reached ACTIVE (exit {child.wait()}; killed after {START_TIMEOUT_S:.0f} s if negative): "
                        f"{''.join(seen)[-800:]} {err[-800:]}")  # fmt: skip
        watchdog.cancel()
        child.send_signal(signal.SIGTERM)
        out, _ = child.communicate(timeout=60)
    finally:
        watchdog.cancel()
        if child.poll() is None:
            child.kill()
    assert child.returncode == 0, err_path.read_text()[-2000:]
    summary = json.loads(out.strip().splitlines()[-1])
    assert summary["stop_reason"] == "SIGTERM" and summary["modes"].get("ACTIVE", 0) >= 1
    ep = Dataset(tmp_path / "ds").episode("cli")
    assert ep.n_frames >= 46 and ep.meta["stop_reason"] == "SIGTERM"
    assert ep.meta["policy"] == str(policy) and ep.meta["policy_sha256"] == load_policy(policy).sha256
    assert load_policy(policy).spec.walk_start_agree == 0.2
