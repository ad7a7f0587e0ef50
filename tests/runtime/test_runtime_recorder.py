"""Recording a session: dataset format, segments at gaps, repeated frames skipped, finalised."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rt_helpers import SPEC, TINY_IMAGE, tiny_model, tiny_stats
from xbg.dataset.reader import Dataset
from xbg.runtime.recorder import SessionRecorder
from xbg.runtime.runner import PolicyRunner, RunnerFrame


def _frame(t: float, walk: float = 0.0) -> RunnerFrame:
    rng = np.random.default_rng(int(t * 1000))
    return RunnerFrame(time_s=t, rgb=rng.integers(0, 255, (40, 50, 3), dtype=np.uint8),
                       depth_mm=rng.integers(0, 5000, (40, 50), dtype=np.uint16),
                       motor_current=np.zeros(8), joint_pos_rad=np.zeros(21), walk_goal=np.array([walk, 0, 0]))


def test_recorded_session_reads_back_with_segments(tmp_path: Path) -> None:
    runner = PolicyRunner(tiny_model(variant="depth"), tiny_stats(), SPEC)
    rec = SessionRecorder(tmp_path / "ds", "ep", spec=SPEC, image_size=TINY_IMAGE, behaviour="handwave")
    for tick in (0, 1, 2, 5, 6):  # ticks 3-4 were HOLD: a new segment starts at 5
        f = _frame(tick / 30.0, walk=0.5 * tick)
        rec.add(tick, f, runner.preprocess(f))
    f = _frame(6 / 30.0)
    rec.add(7, f, runner.preprocess(f))  # a repeated camera frame is not stored twice
    path = rec.close(stop_reason="SIGINT")
    assert path is not None
    ep = Dataset(tmp_path / "ds").episode("ep")
    assert ep.n_frames == 5 and ep.meta["stop_reason"] == "SIGINT" and ep.meta["behaviour"] == "handwave"
    np.testing.assert_array_equal(ep.load("segment"), [0, 0, 0, 1, 1])
    np.testing.assert_allclose(ep.load("walk_goal")[:, 0], [0, 0.5, 1.0, 2.5, 3.0])
    assert ep["rgb"].shape == (5, TINY_IMAGE, TINY_IMAGE, 3)


def test_empty_session_leaves_nothing(tmp_path: Path) -> None:
    rec = SessionRecorder(tmp_path / "ds", "ep", spec=SPEC, image_size=TINY_IMAGE)
    assert rec.close() is None
    assert len(Dataset(tmp_path / "ds")) == 0 and not Dataset(tmp_path / "ds").unfinished()


def test_disk_errors_while_recording_never_stop_the_loop(tmp_path: Path) -> None:
    """FI-33 (disk full) in-process: append and finalise both fail; the loop runs on and holds."""
    from rt_fakes import FakeRobot, ScriptedPolicy, target
    from rt_helpers import home_rad
    from xbg.runtime.clock import FakeClock
    from xbg.runtime.gate import SafetyGate
    from xbg.runtime.loop import LoopConfig, run_loop

    class FullDisk(SessionRecorder):
        def add(self, tick: int, frame: RunnerFrame, prepared: object) -> None:  # type: ignore[override]
            raise OSError(28, "No space left on device")

        def close(self, **meta: object) -> Path | None:
            raise OSError(28, "No space left on device")

    clock = FakeClock(0.0)
    robot = FakeRobot(clock)
    policy = ScriptedPolicy(clock, lambda k: target(home_rad(), (0.9, 0, 0)))
    policy.robot = robot
    rec = FullDisk(tmp_path / "ds", "ep", spec=SPEC, image_size=TINY_IMAGE)
    report = run_loop(robot, policy, SafetyGate(SPEC), clock=clock, config=LoopConfig(max_ticks=30), recorder=rec,
                      status=lambda s: None)
    assert report.ticks == 30 and report.modes.get("ACTIVE", 0) >= 25
    assert report.counters["recording_frame_failures"] == 30 and report.counters["recording_failed"] == 1
    assert np.all(robot.sent[-1][2] == 0), "the stop command must still go out"
