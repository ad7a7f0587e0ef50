"""``run_experiment`` end to end on the toy simulation: report files, blending, CLI errors."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from xbg.evaluate.blending import blending_sequence
from xbg.evaluate.experiment import ExperimentConfig, expand_checkpoints, run_experiment
from xbg.evaluate.rollout import EvalConfig
from xbg.spec.errors import CheckpointError

from evaluate_toy_sim import ToySim


def test_experiment_writes_report_with_blending(tmp_path: Path) -> None:
    config = ExperimentConfig(
        policy="always_wave",
        evaluation=EvalConfig(behaviours=("handwave", "idle"), trials=2, thumbnails=2, thumbnail_px=6),
        blending=6, out_dir=tmp_path, progress=False,
    )  # fmt: skip
    report = run_experiment(config, sim=ToySim())
    on_disk = json.loads((tmp_path / "eval_report.json").read_text())
    assert on_disk["behaviours"]["handwave"]["rate"] == 1.0
    assert on_disk["false_trigger_rate"]["rate"] == 1.0
    chain = blending_sequence(6, config.evaluation.seed_base)
    assert [s["behaviour"] for s in report["blending"]["sequence"]] == chain
    assert report["blending"]["completed"] == chain.count("handwave")
    assert on_disk["config"]["policy"] == "always_wave"
    assert "chained interactions" in (tmp_path / "eval_report.html").read_text()


def test_expand_checkpoints(tmp_path: Path) -> None:
    for epoch in ("epoch_10", "epoch_9", "last"):
        (tmp_path / "run" / epoch).mkdir(parents=True)
        (tmp_path / "run" / epoch / "checkpoint.json").write_text("{}")
    found = expand_checkpoints((tmp_path / "run", tmp_path / "run" / "epoch_9"))
    assert [p.name for p in found] == ["epoch_9", "epoch_10", "epoch_9"]  # epoch order, last/ left out
    (tmp_path / "stopped" / "last").mkdir(parents=True)
    (tmp_path / "stopped" / "last" / "checkpoint.json").write_text("{}")
    assert [p.name for p in expand_checkpoints((tmp_path / "stopped",))] == ["last"]
    with pytest.raises(CheckpointError, match="checkpoint.json"):
        expand_checkpoints((tmp_path,))
