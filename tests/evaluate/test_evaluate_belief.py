"""The behaviour belief kept per trial: 10 Hz readings, what it was read as, in the report."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from xbg.evaluate.belief import BeliefLog, read_as_counts, trace_arrays
from xbg.evaluate.report import build_report, write_report
from xbg.evaluate.rollout import EvalConfig, evaluate_policy
from xbg.evaluate.runs import format_runs, load_runs, summarise_runs
from xbg.evaluate.trial import TrialResult
from xbg.runtime.gate_config import GateConfig
from xbg.spec.behaviours import BEHAVIOURS
from xbg.spec.control import RunnerFrame
from xbg.spec.robot import ICUB_SIM

from evaluate_toy_sim import ToySim

WAVE, SHAKE = BEHAVIOURS.index("handwave"), BEHAVIOURS.index("handshake")


def _onehot(index: int, p: float = 0.9) -> np.ndarray:
    out = np.full(len(BEHAVIOURS), (1 - p) / (len(BEHAVIOURS) - 1))
    out[index] = p
    return out


def test_readings_are_kept_at_10_hz_and_read_as_the_highest_mean_after_the_cue() -> None:
    log = BeliefLog()
    probability = [0.6 + 0.005 * step for step in range(60)]
    for step in range(60):  # 2 s at 30 Hz: handshake for 1.5 s, then handwave
        log.add(step / 30, _onehot(SHAKE if step < 45 else WAVE, probability[step]))
    whole, after_cue = log.summary(), log.summary(read_from_s=1.5)
    assert whole is not None and after_cue is not None
    assert whole["read_as"] == "handshake" and after_cue["read_as"] == "handwave"
    kept = list(range(0, 60, 3))
    late = [_onehot(WAVE, probability[s]) for s in kept if s >= 45]
    assert after_cue["mean"]["handwave"] == pytest.approx(np.mean(late, axis=0)[WAVE], abs=1e-3)
    assert after_cue["trace"] == whole["trace"]  # the trace keeps every reading
    times, p = trace_arrays(after_cue)
    np.testing.assert_allclose(times, np.arange(20) / 10, atol=1e-3)
    assert p.shape == (20, len(BEHAVIOURS))
    np.testing.assert_allclose(p[3], _onehot(SHAKE, probability[9]), atol=0.005)  # percent rounding
    np.testing.assert_allclose(p.sum(axis=1), 1.0, atol=0.04)
    assert log.summary(read_from_s=5.0)["read_as"] == "handshake"  # type: ignore[index]  # no reading that late: all


def test_no_reading_no_summary_and_a_wrong_class_count_is_refused() -> None:
    log = BeliefLog()
    log.add(0.0, None)
    assert log.summary() is None
    with pytest.raises(ValueError, match="7 classes|expected 7"):
        log.add(0.1, np.ones(3) / 3)


class _ReadingPolicy:
    """Holds still and reads every frame as ``read``: a stand-in for a checkpoint's head."""

    name = "reader"

    def __init__(self, read: int) -> None:
        self.read = read
        self.ticks = 0

    def reset(self) -> None:
        self.ticks = 0

    def preprocess(self, frame: RunnerFrame) -> RunnerFrame:
        return frame

    def infer(self, frame: RunnerFrame) -> np.ndarray:
        self.ticks += 1
        return np.concatenate([frame.joint_pos_rad, np.zeros(ICUB_SIM.n_walk)])

    @property
    def latest_belief(self) -> np.ndarray | None:
        return None if self.ticks < 5 else _onehot(self.read)  # none during a warm-up


def test_trials_keep_the_belief_and_the_report_counts_what_each_scene_was_read_as(tmp_path: Path) -> None:
    config = EvalConfig(behaviours=("handwave", "idle"), trials=2, thumbnails=0)
    trials = evaluate_policy(ToySim(), _ReadingPolicy(SHAKE), config, gate=GateConfig(), progress=False)
    assert all(t.belief is not None and t.belief["read_as"] == "handshake" for t in trials)
    assert all(t.belief["read_from_s"] == 0.5 for t in trials)  # type: ignore[index]  # the scene's cue
    times, _ = trace_arrays(trials[0].belief)  # type: ignore[arg-type]
    assert times[0] == pytest.approx(4 / 30, abs=1e-3) and len(times) == 29  # from the first reading, 3 s scene
    report = build_report(trials, policy="reader")
    assert report["read_as"] == {"handwave": {"handshake": 2}, "idle": {"handshake": 2}}
    json_path, html_path = write_report(tmp_path, report, trials)
    page = html_path.read_text()
    assert "What the network read" in page and "handshake (0.90)" in page
    # Pooling reads the rows back, belief included.
    pooled = load_runs([json_path])
    assert [t.belief for t in pooled["reader"]] == [t.belief for t in trials]
    summary = summarise_runs({"a": pooled["reader"], "b": pooled["reader"][:1]})
    assert summary["across"]["read_as"] == {"handwave": {"handshake": 3}, "idle": {"handshake": 2}}
    assert "read as, handwave: handshake 3" in format_runs(summary)


def test_policies_without_a_belief_leave_it_out() -> None:
    plain = TrialResult(behaviour="walk", seed=1, success=True, reason="success", response_time_s=1.0,
                        duration_s=5.0, policy="frozen")  # fmt: skip
    assert read_as_counts([plain]) is None
    report = build_report([plain], policy="frozen")
    assert report["read_as"] is None and report["trials"][0]["belief"] is None


def test_the_page_plots_the_readings_of_the_trials_it_shows_frames_of() -> None:
    import xml.etree.ElementTree as ET

    from xbg.evaluate.html import belief_plot_svg, render_html

    log = BeliefLog()
    for step in range(45):
        log.add(step / 30, _onehot(SHAKE if step < 20 else WAVE))
    belief = log.summary(read_from_s=0.7)
    assert belief is not None
    svg = ET.fromstring(belief_plot_svg(belief))
    lines = svg.findall("{http://www.w3.org/2000/svg}polyline")
    assert len(lines) == len(BEHAVIOURS) and all(len(line.get("points", "").split()) == 15 for line in lines)
    assert [e.get("stroke-dasharray") for e in svg.findall("{http://www.w3.org/2000/svg}line")] == ["3,3"]  # the cue
    frames = (np.zeros((8, 8, 3), np.uint8),)
    shown = TrialResult(behaviour="handwave", seed=3, success=False, reason="late", response_time_s=None,
                        duration_s=1.5, policy="reader", belief=belief, frames=frames)  # fmt: skip
    page = render_html(build_report([shown], policy="reader"), [shown])
    assert page.count("<polyline") == len(BEHAVIOURS) and "What the network read (dashed: the cue)" in page
