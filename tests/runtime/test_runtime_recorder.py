"""Recording a session: dataset format, segments at gaps, repeated frames skipped, finalised."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rt_helpers import SPEC, TINY_IMAGE, tiny_model, tiny_stats
from xbg.dataset.reader import Dataset
from xbg.runtime.gate import ACTIVE
from xbg.runtime.recorder import SessionRecorder, command_fields
from xbg.runtime.runner import PolicyRunner, RunnerFrame
from xbg.spec.control import Command


def _frame(t: float, walk: float = 0.0) -> RunnerFrame:
    rng = np.random.default_rng(int(t * 1000))
    return RunnerFrame(time_s=t, rgb=rng.integers(0, 255, (40, 50, 3), dtype=np.uint8),
                       depth_mm=rng.integers(0, 5000, (40, 50), dtype=np.uint16),
                       motor_current=np.zeros(8), joint_pos_rad=np.zeros(21), walk_goal=np.array([walk, 0, 0]))


def test_recorded_session_reads_back_with_segments(tmp_path: Path) -> None:
    runner = PolicyRunner(tiny_model(variant="depth"), tiny_stats(), SPEC)
    rec = SessionRecorder(tmp_path / "ds", "ep", spec=SPEC, image_size=TINY_IMAGE, behaviour="handwave")
    sent = Command(joint_ref_rad=np.full(SPEC.n_joints, 0.25), walk_goal=np.array([0.5, 0.0, -0.1]), mode=ACTIVE)
    for tick in (0, 1, 2, 5, 6):  # ticks 3-4 were HOLD: a new segment starts at 5
        f = _frame(tick / 30.0, walk=0.5 * tick)
        proposal = None if tick == 0 else np.full(SPEC.target_dim, tick / 10)  # tick 0: warm-up
        rec.add(tick, f, runner.preprocess(f), proposal=proposal, command=None if tick == 0 else sent)
    f = _frame(6 / 30.0)
    rec.add(7, f, runner.preprocess(f), proposal=None, command=None)  # a repeated camera frame is not stored twice
    path = rec.close(stop_reason="SIGINT")
    assert path is not None
    ep = Dataset(tmp_path / "ds").episode("ep")
    assert ep.n_frames == 5 and ep.meta["stop_reason"] == "SIGINT" and ep.meta["behaviour"] == "handwave"
    np.testing.assert_array_equal(ep.load("segment"), [0, 0, 0, 1, 1])
    np.testing.assert_allclose(ep.load("walk_goal")[:, 0], [0, 0.5, 1.0, 2.5, 3.0])
    assert ep["rgb"].shape == (5, TINY_IMAGE, TINY_IMAGE, 3)
    # What each frame's tick proposed and sent, beside it.
    np.testing.assert_array_equal(ep.load("proposed"), [False, True, True, True, True])
    np.testing.assert_allclose(ep.load("proposal")[:, 0], [0, 0.1, 0.2, 0.5, 0.6], rtol=1e-6)
    np.testing.assert_array_equal(ep.load("gate_mode"), [0, 2, 2, 2, 2])
    np.testing.assert_array_equal(ep.load("sent_walk_goal")[1], np.float32([0.5, 0.0, -0.1]))
    assert set(ep.meta["extra_fields"]) == set(command_fields(SPEC))


def test_empty_session_leaves_nothing(tmp_path: Path) -> None:
    rec = SessionRecorder(tmp_path / "ds", "ep", spec=SPEC, image_size=TINY_IMAGE)
    assert rec.close() is None
    assert len(Dataset(tmp_path / "ds")) == 0 and not Dataset(tmp_path / "ds").unfinished()


def test_disk_errors_while_recording_never_stop_the_loop(tmp_path: Path) -> None:
    """FI-33 (disk full) in-process: the disk fills after 10 frames; the loop runs on, the
    recording stops with one error, the 10 frames before it are finalised and readable."""
    from rt_fakes import FakeRobot, ScriptedPolicy, target
    from rt_helpers import home_rad
    from xbg.runtime.clock import FakeClock
    from xbg.runtime.gate import SafetyGate
    from xbg.runtime.loop import LoopConfig, run_loop

    class Prepares(ScriptedPolicy):  # frames prepared as a network's runner prepares them
        runner = PolicyRunner(tiny_model(variant="depth"), tiny_stats(), SPEC)

        def preprocess(self, frame: RunnerFrame) -> object:  # type: ignore[override]
            return self.runner.preprocess(frame)

    clock = FakeClock(0.0)
    robot = FakeRobot(clock)
    policy = Prepares(clock, lambda k: target(home_rad(), (0.9, 0, 0)))
    policy.robot = robot
    rec = SessionRecorder(tmp_path / "ds", "ep", spec=SPEC, image_size=TINY_IMAGE)
    append = rec.writer.append
    calls = []

    def fills_up(**row: object) -> None:
        calls.append(1)
        if len(calls) > 10:
            raise OSError(28, "No space left on device")
        append(**row)

    rec.writer.append = fills_up  # type: ignore[method-assign]
    report = run_loop(robot, policy, SafetyGate(SPEC), clock=clock, config=LoopConfig(max_ticks=60), recorder=rec,
                      status=lambda s: None)
    assert report.ticks == 60 and report.modes.get("ACTIVE", 0) >= 50
    assert report.counters["recording_failed"] == 1 and "No space left on device" in (report.recording_error or "")
    assert len(calls) == 11, "after the first failure the writer stops trying"
    assert np.all(robot.sent[-1][2] == 0), "the stop command must still go out"
    ep = Dataset(tmp_path / "ds").episode("ep")
    assert ep.n_frames == 10 and ep.meta["recording_error"].startswith("OSError") and ep.meta["frames_dropped"] >= 40


def test_a_recorded_session_holds_what_each_tick_proposed_and_sent(tmp_path: Path) -> None:
    """The recording beside the loop's own account of its ticks (``on_tick``): every stored
    frame has its tick's proposal, the gate's command and mode, bit for bit in float32."""
    from rt_fakes import FakeRobot, ScriptedPolicy, target
    from rt_helpers import home_rad
    from xbg.runtime.clock import FakeClock
    from xbg.runtime.gate import SafetyGate
    from xbg.runtime.loop import LoopConfig, Tick, run_loop
    from xbg.runtime.recorder import GATE_MODE_CODES

    class Prepares(ScriptedPolicy):
        runner = PolicyRunner(tiny_model(variant="depth"), tiny_stats(), SPEC)

        def preprocess(self, frame: RunnerFrame) -> object:  # type: ignore[override]
            return self.runner.preprocess(frame)

    clock = FakeClock(0.0)
    robot = FakeRobot(clock)
    policy = Prepares(clock, lambda k: target(home_rad() + (0.2 if k >= 20 else 0.0), (0.9, 0, 0)))  # a step at tick 20
    policy.robot = robot
    rec = SessionRecorder(tmp_path / "ds", "ep", spec=SPEC, image_size=TINY_IMAGE)
    ticks: list[Tick] = []
    run_loop(robot, policy, SafetyGate(SPEC), clock=clock, config=LoopConfig(max_ticks=40), recorder=rec,
             status=lambda s: None, on_tick=ticks.append)  # fmt: skip
    ep = Dataset(tmp_path / "ds").episode("ep")
    stored = [t for t in ticks if t.proposal is not None]  # the ticks whose frame the policy consumed
    assert ep.n_frames == len(stored) >= 30
    np.testing.assert_array_equal(ep.load("proposal"), np.float32([t.proposal for t in stored]))
    np.testing.assert_array_equal(ep.load("sent_joint_ref_rad"), np.float32([t.command.joint_ref_rad for t in stored]))
    np.testing.assert_array_equal(ep.load("sent_walk_goal"), np.float32([t.command.walk_goal for t in stored]))
    np.testing.assert_array_equal(ep.load("gate_mode"), [GATE_MODE_CODES[t.command.mode] for t in stored])
    modes = ep.load("gate_mode")
    assert ep.load("proposed").all() and modes[0] == GATE_MODE_CODES["HOLD"] and modes[-1] == GATE_MODE_CODES["ACTIVE"]
    # The gate moves the arms towards the step at its capped rate: sent differs from proposed.
    assert np.abs(ep.load("sent_joint_ref_rad") - ep.load("proposal")[:, : SPEC.n_joints]).max() > 0


def test_a_slow_disk_drops_frames_instead_of_holding_the_loop(tmp_path: Path) -> None:
    """The writer falls behind: ``add`` never waits; frames that find the queue full are dropped
    and the next stored one starts a new segment."""
    import threading
    import time

    runner = PolicyRunner(tiny_model(variant="depth"), tiny_stats(), SPEC)
    rec = SessionRecorder(tmp_path / "ds", "ep", spec=SPEC, image_size=TINY_IMAGE, max_pending_frames=2)
    gate, writing = threading.Event(), threading.Event()
    append = rec.writer.append

    def stuck(**row: object) -> None:
        writing.set()
        gate.wait(10)  # the disk answers only when released
        append(**row)

    rec.writer.append = stuck  # type: ignore[method-assign]
    for tick in range(8):
        f = _frame(tick / 30.0)
        rec.add(tick, f, runner.preprocess(f), proposal=None, command=None)  # returns at once although nothing is written
        if tick == 0:  # the writer holds frame 0, so frames 1-2 fill the queue and 3-7 find it full
            assert writing.wait(10)
    assert rec.dropped == 5
    gate.set()
    while rec.frames < 8 - rec.dropped:  # the disk catches up
        time.sleep(0.01)
    for tick in (8, 9):
        f = _frame(tick / 30.0)
        rec.add(tick, f, runner.preprocess(f), proposal=None, command=None)
    rec.close()
    ep = Dataset(tmp_path / "ds").episode("ep")
    assert ep.n_frames == 10 - rec.dropped and ep.meta["frames_dropped"] == rec.dropped
    segments = ep.load("segment")
    assert segments[0] == 0 and list(segments[-2:]) == [1, 1]  # the dropped frames split the recording
