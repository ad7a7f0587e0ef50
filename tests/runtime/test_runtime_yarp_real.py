"""The YARP backend against real YARP ports: YARP's own Python bindings in local mode (every
port in this process, no name server), a camera publisher sending BGR images and float depth in
metres, and a stand-in walking-coordinator reading the goal and the joint references.

The control boards are the one part faked here: the ``yarp-middleware`` wheel that ``make
test-yarp`` builds links no device plugin into its Python module, so ``remotecontrolboardremapper``
cannot be opened from it; ``tests/runtime/test_runtime_yarp_backend.py`` covers the boards
against the fake of YARP's documented behaviour. Without the bindings this file is skipped.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

yarp = pytest.importorskip("yarp")
pytestmark = pytest.mark.yarp

from rt_fakes import ScriptedPolicy, target  # noqa: E402
from xbg.runtime.clock import MonotonicClock  # noqa: E402
from xbg.runtime.gate import SafetyGate  # noqa: E402
from xbg.runtime.gate_config import GateConfig  # noqa: E402
from xbg.runtime.loop import LoopConfig, run_loop  # noqa: E402
from xbg.runtime.yarp_backend import YarpBackend, YarpConfig  # noqa: E402
from xbg.spec.robot import ERGOCUB  # noqa: E402

CONFIG = YarpConfig(rgb_carrier="tcp", depth_carrier="tcp", command_carrier="fast_tcp", channel_order="bgr")
H, W = 24, 32


HOME_DEG = np.rad2deg(np.mean(ERGOCUB.limits_rad(), axis=0))


class Boards:
    """Stands in for the remapped control boards: encoders at mid-range, stamped now on YARP's
    clock, and currents of zero. It fills the backend's own vectors, as the remapper fills the
    buffers it is given."""

    backend: YarpBackend

    def viewIEncodersTimed(self) -> Any:  # noqa: N802 (YARP's name)
        return self

    def viewICurrentControl(self) -> Any:  # noqa: N802
        return self

    def getEncodersTimed(self, q: Any, t: Any) -> bool:  # noqa: N802
        for i, value in enumerate(HOME_DEG):
            self.backend._q_deg.set(i, float(value))
            self.backend._t_s.set(i, yarp.now())
        return True

    def getCurrents(self, values: Any) -> bool:  # noqa: N802
        return True

    def close(self) -> None:
        pass


class Backend(YarpBackend):
    def _control_board(self) -> Any:
        boards = Boards()
        boards.backend = self
        return boards


class Robot:
    """The camera's output ports and the walking-coordinator's input ports, real YARP ports."""

    def __init__(self) -> None:
        self.rgb_out, self.depth_out = yarp.BufferedPortImageRgb(), yarp.BufferedPortImageFloat()
        self.goal_in, self.joints_in = yarp.BufferedPortBottle(), yarp.BufferedPortBottle()
        for port, name in ((self.rgb_out, CONFIG.rgb_port), (self.depth_out, CONFIG.depth_port),
                           (self.goal_in, CONFIG.goal_port), (self.joints_in, CONFIG.joints_port)):  # fmt: skip
            assert port.open(name), name
        self.goal_in.setStrict()  # keep every goal, to count them
        self.joints_in.setStrict()
        self.goals: list[tuple[float, list[float]]] = []
        self.states: list[tuple[list[str], list[float]]] = []
        self.frames = 0

    def publish(self, rgb: np.ndarray, depth_m: np.ndarray) -> None:
        """One camera frame: BGR bytes (``channel_order="bgr"``), depth as float metres."""
        self.frames += 1
        stamp = yarp.Stamp(self.frames, yarp.now())
        bgr = np.ascontiguousarray(rgb[..., ::-1])
        img = self.rgb_out.prepare()
        img.resize(W, H)
        img.setExternal(bgr.data, W, H)
        self.rgb_out.setEnvelope(stamp)
        self.rgb_out.write(True)  # strict: the next frame waits for this one to go out
        depth = np.ascontiguousarray(depth_m, np.float32)
        dimg = self.depth_out.prepare()
        dimg.resize(W, H)
        dimg.setExternal(depth.data, W, H)
        self.depth_out.setEnvelope(stamp)
        self.depth_out.write(True)

    def drain(self) -> None:
        """Everything the stand-in walking-coordinator has received so far."""
        while (goal := self.goal_in.read(False)) is not None:
            self.goals.append((time.monotonic(), [goal.get(i).asFloat64() for i in range(goal.size())]))
        while (state := self.joints_in.read(False)) is not None:
            names, positions = state.get(0).asList(), state.get(1).asList()
            self.states.append(([names.get(i).asString() for i in range(names.size())],
                                [positions.get(i).asFloat64() for i in range(positions.size())]))  # fmt: skip

    def close(self) -> None:
        for port in (self.rgb_out, self.depth_out, self.goal_in, self.joints_in):
            port.close()


@pytest.fixture
def robot() -> Iterator[Robot]:
    yarp.Network.setLocalMode(True)
    yarp.Network.init()
    r = Robot()
    yield r
    r.close()
    yarp.Network.fini()


def _images(seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    return rng.integers(1, 255, (H, W, 3), dtype=np.uint8), rng.uniform(0.3, 6.0, (H, W)).astype(np.float32)


def _wait(condition: Any, timeout_s: float = 2.0) -> None:
    end = time.monotonic() + timeout_s
    while not condition() and time.monotonic() < end:
        time.sleep(0.01)


def test_real_ports_deliver_rgb_and_millimetres(robot: Robot) -> None:
    backend = Backend(MonotonicClock(), config=CONFIG, start_threads=False)
    rgb, depth_m = _images()
    depth_m[0, 0] = np.nan  # a RealSense hole
    depth_m[0, 1] = 1.2344
    robot.publish(rgb, depth_m)
    _wait(lambda: backend._rgb_in.getPendingReads() > 0 and backend._depth_in.getPendingReads() > 0)
    obs = backend.read()
    np.testing.assert_array_equal(obs.rgb, rgb)
    assert obs.depth_mm.dtype == np.uint16 and obs.depth_mm[0, 0] == 0 and obs.depth_mm[0, 1] == 1234
    np.testing.assert_array_equal(obs.depth_mm[1:], np.rint(depth_m[1:].astype(np.float64) * 1000).astype(np.uint16))
    assert obs.camera_ok and abs(obs.camera_stamp_s - MonotonicClock().now_s()) < 0.5
    backend.close()


def test_a_command_reaches_the_coordinator_as_three_floats_and_a_human_state(robot: Robot) -> None:
    backend = Backend(MonotonicClock(), config=CONFIG, start_threads=False)
    q = np.linspace(-0.3, 0.3, ERGOCUB.n_joints)
    backend.send(q, np.array([0.25, -0.5, 0.0]))
    _wait(lambda: (robot.drain(), bool(robot.goals and robot.states))[1])
    assert robot.goals[0][1] == [0.25, -0.5, 0.0]
    names, positions = robot.states[0]
    assert names == list(ERGOCUB.model_joint_names)
    np.testing.assert_array_equal(positions, q)
    backend.close()


def test_the_loop_streams_goals_every_tick_and_holds_when_the_camera_stops(robot: Robot) -> None:
    """The walking-coordinator stops the robot when no goal comes for 1 s: the loop sends one
    every tick, the zero goal of a HOLD too once the camera has stopped."""
    clock = MonotonicClock()
    backend = Backend(clock, config=CONFIG, start_threads=False)
    stop_camera = threading.Event()

    def camera() -> None:
        k = 0
        while not stop_camera.is_set():
            robot.publish(*_images(k))
            k += 1
            time.sleep(1 / 30)

    thread = threading.Thread(target=camera, daemon=True)
    thread.start()
    _wait(lambda: backend._rgb_in.getPendingReads() > 0)
    q0 = np.deg2rad(HOME_DEG)
    policy = ScriptedPolicy(clock, lambda tick: target(q0, (0.6, 0.0, 0.0)))  # type: ignore[arg-type]
    camera_stopped_s: list[float] = []

    def on_tick(tick: Any) -> None:
        robot.drain()
        if tick.index == 45:
            stop_camera.set()
            camera_stopped_s.append(time.monotonic())

    report = run_loop(backend, policy, SafetyGate(ERGOCUB, GateConfig()), clock=clock,
                      config=LoopConfig(max_ticks=90, guard_deadline_s=None), status=lambda s: None, on_tick=on_tick)  # fmt: skip
    thread.join()
    robot.drain()
    backend.close()
    times = np.array([t for t, _ in robot.goals])
    # Half the coordinator's 1 s: a loaded 2-core machine stalls the loop's thread now and then
    # (0.27 s measured beside a two-process training), a backend that skips HOLD ticks leaves > 1 s.
    assert len(robot.goals) >= 85 and np.max(np.diff(times)) < 0.5, (len(robot.goals), np.max(np.diff(times)))
    walking = [g for t, g in robot.goals if t < camera_stopped_s[0]]
    assert max(g[0] for g in walking) > 0.1  # it walked while it saw
    after = [g for t, g in robot.goals if t > camera_stopped_s[0] + 0.3]
    assert after and all(g == [0.0, 0.0, 0.0] for g in after)  # zero walk once the frames are stale
    assert report.counters.get("camera_stale", 0) > 0, report.counters
