"""Across-run summaries: pooling a run's split reports, the spread between runs, refusals."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from xbg.cli.main import main
from xbg.dataset.atomic import write_json_atomic
from xbg.evaluate.report import build_report
from xbg.evaluate.runs import load_runs, summarise_runs
from xbg.evaluate.trial import TrialResult
from xbg.spec.behaviours import INTERACTIVE
from xbg.spec.errors import DataError

T_975_DF2 = 4.302652729911275  # Student t, 97.5 % quantile, 2 degrees of freedom (tables)


def _trials(successes: dict[str, int], n: int = 4) -> list[TrialResult]:
    out = []
    for b, k in successes.items():
        for i in range(n):
            ok = i < k
            out.append(TrialResult(behaviour=b, seed=1000 * len(out) + i, success=ok, reason="success" if ok else "late",
                                   response_time_s=1.0 if ok else None, duration_s=10.0, policy="p"))  # fmt: skip
    return out


def _write(path: Path, trials: list[TrialResult], checkpoint: str) -> Path:
    report = build_report(trials, policy="p", checkpoints=[checkpoint],
                          selection={"rule": "one", "candidates": [], "selected": checkpoint})  # fmt: skip
    path.mkdir(parents=True)
    write_json_atomic(path / "eval_report.json", report)
    return path / "eval_report.json"


def test_split_reports_pool_and_runs_spread(tmp_path: Path) -> None:
    per_run = {"a": 4, "b": 2, "c": 3}  # successes out of 4 in every interactive behaviour
    for name, k in per_run.items():
        trials = _trials({b: k for b in INTERACTIVE} | {"idle": 4})
        half = len(trials) // 2  # one run evaluated by two processes
        _write(tmp_path / name / "p1", trials[:half], f"run_{name}/epoch_4")
        _write(tmp_path / name / "p2", trials[half:], f"run_{name}/epoch_4")
    runs = load_runs([tmp_path])
    assert sorted(runs) == ["run_a/epoch_4", "run_b/epoch_4", "run_c/epoch_4"]
    assert all(len(t) == 4 * (len(INTERACTIVE) + 1) for t in runs.values())
    summary = summarise_runs(runs)
    means = {row["run"]: row["mean_rate"] for row in summary["runs"]}
    assert means == {"run_a/epoch_4": 1.0, "run_b/epoch_4": 0.5, "run_c/epoch_4": 0.75}
    across = summary["across"]
    assert across["n_runs"] == 3 and across["mean"] == pytest.approx(0.75)
    assert across["sd"] == pytest.approx(0.25)  # sample SD of 1.0, 0.5, 0.75
    half_width = T_975_DF2 * 0.25 / math.sqrt(3)
    assert across["t95"] == pytest.approx([0.75 - half_width, 1.0])  # clipped to [0, 1]
    assert across["pooled"]["handwave"]["successes"] == 9 and across["pooled"]["handwave"]["trials"] == 12
    assert summary["runs"][0]["false_trigger_rate"] == 0.0


def test_a_trial_counted_twice_is_refused(tmp_path: Path) -> None:
    trials = _trials({"handwave": 2})
    _write(tmp_path / "x", trials, "run/epoch_1")
    _write(tmp_path / "y", trials[:1], "run/epoch_1")
    with pytest.raises(DataError, match="also in") as info:
        load_runs([tmp_path / "x", tmp_path / "y"])
    assert "x/eval_report.json" in str(info.value) and "y" in str(info.value)


def test_a_walking_network_makes_another_run_of_the_same_checkpoint(tmp_path: Path) -> None:
    trials = _trials({"handwave": 2})
    _write(tmp_path / "alone", trials, "run/epoch_4")
    split = json.loads(_write(tmp_path / "split", trials, "run/epoch_4").read_text())
    write_json_atomic(tmp_path / "split" / "eval_report.json", {**split, "config": {"walking_checkpoint": "w/epoch_4"}})
    assert sorted(load_runs([tmp_path])) == ["run/epoch_4", "run/epoch_4 + walking w/epoch_4"]


def test_runs_of_different_behaviours_are_not_compared(tmp_path: Path) -> None:
    _write(tmp_path / "a", _trials({"handwave": 2, "walk": 1}), "a")
    _write(tmp_path / "b", _trials({"handwave": 2}), "b")
    with pytest.raises(DataError, match="different interactive behaviours"):
        summarise_runs(load_runs([tmp_path]))


def test_bad_paths_and_files_name_the_source(tmp_path: Path) -> None:
    with pytest.raises(DataError, match="no such report"):
        load_runs([tmp_path / "missing.json"])
    (tmp_path / "empty").mkdir()
    with pytest.raises(DataError, match="no eval_report.json"):
        load_runs([tmp_path / "empty"])
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(DataError, match="bad.json"):
        load_runs([tmp_path / "bad.json"])
    (tmp_path / "other.json").write_text(json.dumps({"schema": "something/1"}))
    with pytest.raises(DataError, match="schema"):
        load_runs([tmp_path / "other.json"])
    report = json.loads(_write(tmp_path / "r", _trials({"handwave": 1}), "r").read_text())
    report["trials"][2] = {"behaviour": "handwave", "seed": 7}  # a row cut short
    (tmp_path / "cut.json").write_text(json.dumps(report))
    with pytest.raises(DataError, match=r"cut.json.*trial 2 is not a trial row"):
        load_runs([tmp_path / "cut.json"])


def test_cli_prints_and_writes_the_summary(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _write(tmp_path / "a", _trials({"handwave": 4, "handshake": 2}), "a/epoch_4")
    _write(tmp_path / "b", _trials({"handwave": 2, "handshake": 2}), "b/epoch_4")
    assert main(["eval-runs", str(tmp_path / "a"), str(tmp_path / "b"), "--out", str(tmp_path / "s.json")]) == 0
    out = capsys.readouterr().out
    assert "across 2 runs: mean 62.5 %" in out and "a/epoch_4" in out
    assert json.loads((tmp_path / "s.json").read_text())["across"]["n_runs"] == 2
    assert main(["eval-runs", str(tmp_path / "nothing")]) == 1
    assert "nothing" in capsys.readouterr().err
