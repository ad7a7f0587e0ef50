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
