"""The simulator backend under the real loop and gate (needs an OpenGL context)."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest

from rt_fakes import ScriptedPolicy, target
from rt_helpers import tiny_model, tiny_stats
from xbg.runtime.clock import FakeClock
from xbg.runtime.gate import SafetyGate
from xbg.runtime.loop import LoopConfig, run_loop
from xbg.runtime.runner import PolicyRunner, RunnerConfig
from xbg.spec.robot import ICUB_SIM

pytestmark = pytest.mark.gl
LO, HI = ICUB_SIM.limits_rad()


@pytest.fixture(scope="module")
def backend_factory() -> Iterator[object]:
    sim = pytest.importorskip("xbg.runtime.sim_backend")
    from xbg.sim.render import RenderUnavailable

    made = []

    def make(clock: FakeClock) -> object:
        try:
            b = sim.SimBackend.create(behaviour="handwave", seed=3, clock=clock, image_size=32)
        except RenderUnavailable as exc:
            pytest.skip(f"no GL context: {exc}")
        made.append(b)
        return b

    yield make
    for b in made:
        b.close()


def test_read_returns_training_conventions_and_loop_clock_stamps(backend_factory) -> None:  # type: ignore[no-untyped-def]
    clock = FakeClock(7.0)
    b = backend_factory(clock)
    first = b.read()
    assert first.rgb.dtype == np.uint8 and first.rgb.shape == (32, 32, 3) and first.depth_mm.dtype == np.uint16
    assert first.camera_stamp_s == 7.0 and float(first.extra["sim_time_s"]) == 0.0
    b.send(first.joint_pos_rad, np.zeros(3))
    clock.advance(1 / 30)
    second = b.read()
    assert float(second.extra["sim_time_s"]) == pytest.approx(1 / 30) and second.camera_stamp_s == clock.now_s()


def test_adversarial_policy_on_the_sim_stays_in_envelope(backend_factory) -> None:  # type: ignore[no-untyped-def]
    clock = FakeClock(0.0)
    b = backend_factory(clock)
    policy = ScriptedPolicy(clock, lambda k: target(HI + 0.5, (np.nan, 5.0, -5.0)) if k % 2 else np.full(24, -1e30))
    sent: list[np.ndarray] = []
    report = run_loop(b, policy, SafetyGate(ICUB_SIM), clock=clock, config=LoopConfig(max_ticks=40),
                      status=lambda s: None, on_tick=lambda t: t.command is None or sent.append(np.concatenate([t.command.joint_ref_rad, t.command.walk_goal])))
    cmds = np.stack(sent)
    assert report.ticks == 40 and np.isfinite(cmds).all()
    assert (cmds[:, :21] >= LO + 0.05 - 1e-9).all() and (cmds[:, :21] <= HI - 0.05 + 1e-9).all()
    assert (np.abs(cmds[:, 21:]) <= 1).all()


def test_runner_drives_the_sim_after_warmup(backend_factory) -> None:  # type: ignore[no-untyped-def]
    clock = FakeClock(0.0)
    b = backend_factory(clock)
    runner = PolicyRunner(tiny_model(), tiny_stats(), ICUB_SIM)
    modes: list[str] = []
    report = run_loop(b, runner, SafetyGate(ICUB_SIM), clock=clock, config=LoopConfig(max_ticks=90),
                      status=lambda s: None, on_tick=lambda t: t.command is None or modes.append(t.command.mode))
    assert report.ticks == 90 and len(modes) == 90
    # frames 0..45 (46 frames = 16 steps 3 apart) exist first at tick 45; that output is for
    # 30 frames later, and is sent then
    assert all(m != "ACTIVE" for m in modes[:75]), "commands before the first output was due"
    assert modes[75:] == ["ACTIVE"] * 15, f"modes once due {modes[75:]}"


def test_frozen_sim_camera_holds_within_one_cycle(backend_factory) -> None:  # type: ignore[no-untyped-def]
    """FI-01 against the simulator: the camera stamp sticks for ticks 10-20 (the world goes on)."""
    from dataclasses import replace

    clock = FakeClock(0.0)
    b = backend_factory(clock)
    held: dict[str, float] = {}

    class Frozen:
        tick = -1

        def read(self):  # type: ignore[no-untyped-def]
            self.tick += 1
            obs = b.read()
            if self.tick == 9:
                held["t"] = obs.camera_stamp_s
            if 10 <= self.tick <= 20:
                return replace(obs, camera_stamp_s=held["t"], depth_stamp_s=held["t"])
            return obs

        def send(self, q, w):  # type: ignore[no-untyped-def]
            b.send(q, w)

        def close(self) -> None:
            pass

    policy = ScriptedPolicy(clock, lambda k: target((LO + HI) / 2, (0.9, 0.0, 0.0)))
    cmds: list[tuple[str, np.ndarray]] = []
    run_loop(Frozen(), policy, SafetyGate(ICUB_SIM), clock=clock, config=LoopConfig(max_ticks=30),
             status=lambda s: None, on_tick=lambda t: t.command is None or cmds.append((t.command.mode, t.command.walk_goal)))
    assert all(cmds[k][0] != "ACTIVE" and np.all(cmds[k][1] == 0) for k in range(12, 21)), [m for m, _ in cmds]
    assert cmds[25][0] == "ACTIVE", "did not resume after the camera recovered"


def test_slow_tick_on_the_sim_is_not_a_dropped_frame(backend_factory) -> None:  # type: ignore[no-untyped-def]
    """A 200 ms stall of the loop (an overrun) does not restart warm-up: the paused world lost
    no frame, so the runner keeps its 46 cached frames (a reset would leave 10 by tick 60)."""
    clock = FakeClock(0.0)
    b = backend_factory(clock)
    runner = PolicyRunner(tiny_model(), tiny_stats(), ICUB_SIM, config=RunnerConfig(schedule="now"))

    class Stall:
        tick = -1

        def read(self):  # type: ignore[no-untyped-def]
            self.tick += 1
            if self.tick == 50:
                clock.advance(0.2)
            return b.read()

        def send(self, q, w):  # type: ignore[no-untyped-def]
            b.send(q, w)

        def close(self) -> None:
            pass

    modes: list[str] = []
    run_loop(Stall(), runner, SafetyGate(ICUB_SIM), clock=clock, config=LoopConfig(max_ticks=60, guard_deadline_s=None),
             status=lambda s: None, on_tick=lambda t: t.command is None or modes.append(t.command.mode))
    assert modes[49] == "ACTIVE" and "ACTIVE" in modes[50:55] and runner.cached_frames == 46
