"""The YARP backend against an in-process fake of YARP's documented behaviour."""

from __future__ import annotations

import sys
from collections.abc import Iterator

import numpy as np
import pytest

from fake_yarp import FakeWorld, FakeYarp
from rt_fakes import ScriptedPolicy, target
from xbg.runtime.backend import BackendUnavailableError, BackendWriteError
from xbg.runtime.clock import FakeClock
from xbg.runtime.gate import SafetyGate
from xbg.runtime.loop import LoopConfig, run_loop
from xbg.runtime.yarp_backend import YarpBackend, YarpConfig
from xbg.spec.current_filter import CausalLowpass
from xbg.spec.robot import ERGOCUB

DT = 1.0 / 30.0
LO, HI = ERGOCUB.limits_rad()
HOME_RAD = (LO + HI) / 2


@pytest.fixture
def world(monkeypatch: pytest.MonkeyPatch) -> Iterator[FakeWorld]:
    w = FakeWorld(clock=FakeClock(50.0))
    monkeypatch.setitem(sys.modules, "yarp", FakeYarp(w))
    yield w


def _publish(world: FakeWorld, rgb: np.ndarray, depth_m: np.ndarray, q_rad: np.ndarray = HOME_RAD) -> None:
    world.publish_rgb(rgb)
    world.publish_depth_m(depth_m)
    world.set_joints(np.rad2deg(q_rad))


def _images(seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    return rng.integers(1, 255, (48, 64, 3), dtype=np.uint8), rng.uniform(0.3, 6.0, (48, 64)).astype(np.float32)


def test_missing_bindings_name_the_extra_and_conda(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "yarp", None)  # makes `import yarp` raise ImportError
    with pytest.raises(BackendUnavailableError, match=r"robotology.*xbg\[yarp\]"):
        YarpBackend(FakeClock(), start_threads=False)


@pytest.mark.parametrize("order", ["rgb", "bgr"])
def test_colour_order_and_depth_units_converted_at_the_boundary(world: FakeWorld, order: str) -> None:
    world.camera_order = order
    backend = YarpBackend(world.clock, config=YarpConfig(channel_order=order), start_threads=False)  # type: ignore[arg-type]
    rgb, depth_m = _images()
    depth_m[0, 0] = np.nan  # realsense "no data"
    depth_m[0, 1] = 1.2344
    _publish(world, rgb, depth_m)
    obs = backend.read()
    np.testing.assert_array_equal(obs.rgb, rgb)  # RGB order whatever the camera sends
    assert obs.depth_mm.dtype == np.uint16 and obs.depth_mm[0, 0] == 0 and obs.depth_mm[0, 1] == 1234
    np.testing.assert_array_equal(obs.depth_mm[1:], np.rint(depth_m[1:].astype(np.float64) * 1000).astype(np.uint16))
    np.testing.assert_allclose(obs.joint_pos_rad, HOME_RAD, atol=1e-12)  # degrees -> rad


def test_stamps_move_to_the_loop_clock_keeping_their_age(world: FakeWorld) -> None:
    backend = YarpBackend(world.clock, start_threads=False)
    _publish(world, *_images())
    world.clock.advance(0.040)
    obs = backend.read()
    now = world.clock.now_s()
    assert obs.camera_stamp_s == pytest.approx(now - 0.040) and obs.joint_stamp_s == pytest.approx(now - 0.040)


def test_no_new_frame_keeps_old_data_and_flags_it(world: FakeWorld) -> None:
    backend = YarpBackend(world.clock, start_threads=False)
    rgb, depth = _images()
    _publish(world, rgb, depth)
    first = backend.read()
    world.clock.advance(DT)
    again = backend.read()
    assert not again.camera_ok and again.camera_stamp_s == first.camera_stamp_s
    np.testing.assert_array_equal(again.rgb, first.rgb)


def test_stale_encoder_read_fills_old_values_and_returns_false(world: FakeWorld) -> None:
    backend = YarpBackend(world.clock, start_threads=False)
    _publish(world, *_images())
    first = backend.read()
    world.enc_ok = False
    world.clock.advance(DT)
    world.set_joints(np.rad2deg(HOME_RAD + 0.1))  # the robot moved, but the read is stale
    obs = backend.read()
    assert not obs.joint_ok and obs.joint_stamp_s == first.joint_stamp_s
    np.testing.assert_allclose(obs.joint_pos_rad, HOME_RAD, atol=1e-12)


def test_commands_use_configured_ports_and_human_state_layout(world: FakeWorld) -> None:
    world.remotes |= {"/wc2/goal:i", "/wc2/humanState:i"}
    cfg = YarpConfig(goal_port="/wc2/goal:i", joints_port="/wc2/humanState:i", local_prefix="/xbg7")
    backend = YarpBackend(world.clock, config=cfg, start_threads=False)
    q = HOME_RAD + 0.01
    backend.send(q, np.array([0.5, 0.0, -0.25]))
    assert world.received["/wc2/goal:i"] == [[0.5, 0.0, -0.25]]
    (msg,) = world.received["/wc2/humanState:i"]
    assert msg[0] == list(ERGOCUB.model_joint_names) and np.allclose(msg[1], q)
    assert len(msg) == 9 and msg[3] == "root_link"
    assert ("/xbg7/goal:o", "/wc2/goal:i", "fast_tcp") in world.connections
    assert list(sys.modules["yarp"].driver_options["axesNames"].to_python()) == list(ERGOCUB.model_joint_names)


def test_partial_write_raises_after_the_goal_part(world: FakeWorld) -> None:
    backend = YarpBackend(world.clock, start_threads=False)
    world.remotes.discard("/walking-coordinator/humanState:i")  # retargeting reader went away
    with pytest.raises(BackendWriteError, match="humanState"):
        backend.send(HOME_RAD, np.array([0.5, 0.0, 0.0]))
    assert world.received["/walking-coordinator/goal:i"] == [[0.5, 0.0, 0.0]]


def test_current_sampler_applies_the_training_filter(world: FakeWorld) -> None:
    backend = YarpBackend(world.clock, start_threads=False)
    rng = np.random.default_rng(1)
    samples = rng.normal(0, 1, (50, 21))
    for row in samples:
        world.currents = row
        assert backend.sampler.poll_once()
    idx = [ERGOCUB.joint_names.index(j) for j in ERGOCUB.current_joints]
    expected = CausalLowpass(8).filter(samples[:, idx])[-1]
    np.testing.assert_allclose(backend.sampler.value(), expected, atol=1e-12)


def test_loop_over_fake_yarp_holds_on_stale_encoders_and_partial_writes(world: FakeWorld) -> None:
    """End to end: the loop + gate + YARP backend on the fake, FI-08 and FI-24 through YARP."""
    clock = world.clock
    backend = YarpBackend(clock, start_threads=False)
    rgb, depth = _images()

    policy = ScriptedPolicy(clock, lambda k: target(HOME_RAD, (0.9, 0.0, 0.0)))
    ticks = {"n": 0}

    class Driven:
        """Publishes fresh sensor data before each read, then faults it on schedule."""

        def read(self):  # type: ignore[no-untyped-def]
            k = ticks["n"]
            world.publish_rgb(rgb)
            world.publish_depth_m(depth)
            world.enc_ok = not (10 <= k < 14)
            world.set_joints(np.rad2deg(HOME_RAD))
            if k == 20:
                world.remotes.discard("/walking-coordinator/humanState:i")
            if k == 22:
                world.remotes.add("/walking-coordinator/humanState:i")
            ticks["n"] += 1
            return backend.read()

        def send(self, q, w):  # type: ignore[no-untyped-def]
            backend.send(q, w)

        def close(self) -> None:
            backend.close()

    gate = SafetyGate(ERGOCUB)
    modes: list[str] = []
    report = run_loop(Driven(), policy, gate, clock=clock, config=LoopConfig(max_ticks=30), status=lambda s: None,
                      on_tick=lambda t: t.command is None or modes.append(t.command.mode))
    assert report.ticks == 30
    assert modes[10] == "ACTIVE" and modes[12] != "ACTIVE", f"stale encoders: modes {modes[8:16]}"
    goals = world.received["/walking-coordinator/goal:i"]
    assert all(np.isfinite(g).all() for g in goals)
    assert modes[21] != "ACTIVE" and report.counters["write_failed"] >= 1
    assert goals[-1] == [0.0, 0.0, 0.0], "stop must leave a zero walking goal"
