"""A policy served from another process drives the real loop and gate exactly as in-process,
and a server that stalls, dies or sends garbage costs HOLDs within the tick, never a hung loop."""

from __future__ import annotations

import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest

HERE = Path(__file__).parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent / "runtime"))

from rt_fakes import FakeRobot  # noqa: E402
from rt_helpers import SPEC  # noqa: E402
from tiny_server import TinyPolicy  # noqa: E402

from xbg.remote import protocol  # noqa: E402
from xbg.remote.client import RemotePolicy, ServerUnavailable  # noqa: E402
from xbg.runtime.clock import FakeClock  # noqa: E402
from xbg.runtime.gate import SafetyGate  # noqa: E402
from xbg.runtime.gate_config import GateConfig  # noqa: E402
from xbg.runtime.loop import LoopConfig, run_loop  # noqa: E402


@contextmanager
def tiny_server(*flags: str) -> Iterator[tuple[str, subprocess.Popen[str]]]:
    proc = subprocess.Popen([sys.executable, str(HERE / "tiny_server.py"), *flags], stdout=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline() if proc.stdout else ""
        assert line.startswith("PORT "), f"the tiny server did not start: {line!r}"
        yield f"127.0.0.1:{int(line.split()[1])}", proc
    finally:
        proc.kill()
        proc.wait()


def drive(policy: object, ticks: int) -> tuple[list, list[float], object]:
    """The real loop and gate on a fake robot; returns every command, each tick's wall time."""
    clock = FakeClock(100.0)
    robot = FakeRobot(clock)
    gate = SafetyGate(SPEC, GateConfig())
    commands, wall = [], [time.perf_counter()]
    policy.reset()  # type: ignore[attr-defined]

    def on_tick(tick: object) -> None:
        commands.append(tick.command)  # type: ignore[attr-defined]
        wall.append(time.perf_counter())

    report = run_loop(robot, policy, gate, clock=clock, config=LoopConfig(max_ticks=ticks, guard_deadline_s=None),  # type: ignore[arg-type]
                      status=lambda s: None, on_tick=on_tick)  # fmt: skip
    return commands, list(np.diff(wall)), report


def same(a: list, b: list) -> bool:
    return len(a) == len(b) and all(x.mode == y.mode and np.array_equal(x.joint_ref_rad, y.joint_ref_rad)
                                    and np.array_equal(x.walk_goal, y.walk_goal) for x, y in zip(a, b))  # fmt: skip


def test_a_served_policy_drives_the_loop_exactly_as_in_process() -> None:
    local, _, _ = drive(TinyPolicy(), 60)
    with tiny_server() as (address, _):
        remote = RemotePolicy(address, SPEC, timeout_s=5.0)
        assert remote.connect()["name"] == "tiny" and remote.name == f"server {address} (tiny)"
        served, _, report = drive(remote, 60)
        again, _, _ = drive(remote, 60)  # reset: the server's policy starts over
    assert sum(c.mode == "ACTIVE" for c in local) > 50
    assert same(local, served) and same(local, again)
    assert remote.counters["timeouts"] == 0 and report.counters.get("inference_exception", 0) == 0


def test_a_stalled_server_holds_within_the_tick_and_its_late_replies_are_dropped() -> None:
    with tiny_server("--stall-at", "20", "--stall-s", "0.6") as (address, _):
        remote = RemotePolicy(address, SPEC, timeout_s=0.1)
        commands, wall, report = drive(remote, 60)
    held = [i for i, c in enumerate(commands) if "inference_exception" in c.reasons]
    assert held and all(commands[i].mode == "HOLD" for i in held)
    assert max(wall) < 0.1 + 0.25, max(wall)  # no tick waited for the stalled server
    assert commands[-1].mode == "ACTIVE"  # it caught up
    assert remote.counters["timeouts"] == len(held) and remote.counters["stale_replies"] >= 1


def test_a_killed_server_holds_every_tick_after_and_the_loop_goes_on() -> None:
    with tiny_server("--die-at", "15") as (address, proc):
        remote = RemotePolicy(address, SPEC, timeout_s=0.2, reconnect_every_s=0.05)
        t = time.perf_counter()
        commands, wall, report = drive(remote, 50)
        elapsed = time.perf_counter() - t
        assert proc.wait(timeout=5) == 3
    first = next(i for i, c in enumerate(commands) if "inference_exception" in c.reasons)
    assert all(c.mode in ("HOLD", "DISARMED") for c in commands[first:])  # 1 s of faults disarms
    assert report.ticks == 50 and elapsed < 5 and max(wall) < 0.2 + 0.25
    assert remote.counters["disconnects"] == 1


def test_nan_or_a_misshapen_action_is_refused_by_the_gate_that_tick() -> None:
    with tiny_server("--nan-at", "10", "--garbage-at", "20") as (address, _):
        commands, _, report = drive(RemotePolicy(address, SPEC, timeout_s=2.0), 40)
    nan = [c for c in commands if "non_finite_joint" in c.reasons]
    garbage = [c for c in commands if "inference_exception" in c.reasons]
    assert len(nan) == 1 and nan[0].mode == "HOLD" and len(garbage) == 1 and garbage[0].mode == "HOLD"
    assert commands[-1].mode == "ACTIVE"


def test_no_server_is_refused_at_once() -> None:
    with tiny_server() as (address, proc):
        pass  # the server is gone: its port refuses
    remote = RemotePolicy(address, SPEC, connect_timeout_s=1.0)
    with pytest.raises(ServerUnavailable, match="no policy server"):
        remote.connect()
    commands, wall, _ = drive(remote, 10)
    assert all(c.mode in ("HOLD", "DISARMED") for c in commands) and max(wall) < 1.5


def test_frames_round_trip_and_malformed_ones_are_named() -> None:
    arrays = {"rgb": np.arange(24, dtype=np.uint8).reshape(2, 4, 3), "depth_mm": np.array([[1, 65535]], np.uint16),
              "q": np.linspace(-1, 1, 5).astype(">f4"), "empty": np.zeros((0, 3), np.float32)}  # fmt: skip
    frame = protocol.encode({"type": "observe", "seq": 7}, arrays)
    head_len = int.from_bytes(frame[:4], "big")
    header, back = protocol.decode(frame[8 : 8 + head_len], frame[8 + head_len :])
    assert header == {"type": "observe", "seq": 7}
    for name, value in arrays.items():
        np.testing.assert_array_equal(back[name], value)
        assert back[name].dtype.byteorder in "<=|"
    with pytest.raises(protocol.ProtocolError, match="runs past the payload"):
        protocol.decode(frame[8 : 8 + head_len], frame[8 + head_len : -1])
    with pytest.raises(protocol.ProtocolError, match="no array describes"):
        protocol.decode(frame[8 : 8 + head_len], frame[8 + head_len :] + b"x")
    with pytest.raises(protocol.ProtocolError, match="not JSON"):
        protocol.decode(b"{", b"")
    assert protocol.parse_address("localhost:5555") == ("localhost", 5555)
    with pytest.raises(ValueError, match="HOST:PORT"):
        protocol.parse_address("5555")


def test_xbg_eval_scores_a_served_policy_as_its_in_process_twin(tmp_path: Path) -> None:
    sys.path.insert(0, str(HERE.parent / "evaluate"))
    from evaluate_toy_sim import ToySim

    from xbg.evaluate.experiment import ExperimentConfig, run_experiment
    from xbg.evaluate.rollout import EvalConfig, evaluate_policy

    evaluation = EvalConfig(behaviours=("handwave", "idle"), trials=2, thumbnails=0)
    local = evaluate_policy(ToySim(), TinyPolicy(), evaluation, gate=GateConfig(), progress=False)
    with tiny_server() as (address, _):
        report = run_experiment(ExperimentConfig(policy_server=address, server_timeout_s=5.0, evaluation=evaluation,
                                                 out_dir=tmp_path, progress=False), sim=ToySim())  # fmt: skip
    assert report["policy"] == f"server {address} (tiny)"
    served = report["trials"]
    assert [(t["behaviour"], t["seed"], t["success"], t["reason"], t["response_time_s"]) for t in served] == \
        [(t.behaviour, t.seed, t.success, t.reason, t.response_time_s) for t in local]
