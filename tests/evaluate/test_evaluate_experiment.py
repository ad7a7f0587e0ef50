"""``run_experiment`` end to end on the toy simulation: report files, blending, CLI errors."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import pytest

from xbg.evaluate.blending import blending_sequence
from xbg.evaluate.experiment import ExperimentConfig, expand_checkpoints, run_experiment
from xbg.evaluate.rollout import EvalConfig
from xbg.spec.errors import CheckpointError

from evaluate_tiny_checkpoint import tiny_checkpoint
from evaluate_torch_threads import one_torch_thread  # noqa: F401
from evaluate_toy_sim import ToySim


def test_experiment_writes_report_with_blending(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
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
    assert on_disk["config"]["gate"]["walk_start_s"] == 0.0 and on_disk["config"]["gate"]["walk_deadband_on"] == "command" and "walk_deadband" in on_disk["config"]["gate"]["protections"]
    assert "chained interactions" in (tmp_path / "eval_report.html").read_text()
    # The console lists each failed trial with the simulator's account of it.
    seed = report["trials"][-1]["seed"]
    assert f"  idle seed {seed}: false_trigger: the right shoulder rose past -0.8 rad at step" in capsys.readouterr().out


def test_expand_checkpoints(tmp_path: Path) -> None:
    for epoch in ("epoch_10", "average", "epoch_9", "last"):
        (tmp_path / "run" / epoch).mkdir(parents=True)
        (tmp_path / "run" / epoch / "checkpoint.json").write_text("{}")
    found = expand_checkpoints((tmp_path / "run", tmp_path / "run" / "epoch_9"))
    # Epoch order, then the weight average; last/ left out.
    assert [p.name for p in found] == ["epoch_9", "epoch_10", "average", "epoch_9"]
    (tmp_path / "stopped" / "last").mkdir(parents=True)
    (tmp_path / "stopped" / "last" / "checkpoint.json").write_text("{}")
    assert [p.name for p in expand_checkpoints((tmp_path / "stopped",))] == ["last"]
    with pytest.raises(CheckpointError, match="checkpoint.json"):
        expand_checkpoints((tmp_path,))


@pytest.mark.usefixtures("one_torch_thread")
def test_ablation_prints_table_one_beside_the_paper(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    ablation = tuple((v, tiny_checkpoint(tmp_path / v, variant=v)) for v in ("rgb", "depth", "rgbd"))
    config = ExperimentConfig(
        ablation=ablation, evaluation=EvalConfig(behaviours=("handwave",), trials=1, thumbnails=0),
        out_dir=tmp_path / "out", progress=False,
    )  # fmt: skip
    report = run_experiment(config, sim=ToySim())
    measured = [r for r in report["ablation"]["rows"] if r["source"] == "measured"]
    assert [r["variant"] for r in measured] == ["rgb", "depth", "rgbd"]
    # One toy second is all warm-up (the runner needs 46 frames): every variant holds still.
    assert all(r["rates"] == {"handwave": 0.0} for r in measured)
    assert report["checkpoints"] == [str(p) for _, p in ablation]
    out = capsys.readouterr().out
    assert "RGB-D (paper, 30 trials)" in out and "Depth (sim, 1 trials)" in out


@pytest.mark.usefixtures("one_torch_thread")
def test_ensemble_runs_the_checkpoints_as_one_policy(tmp_path: Path) -> None:
    members = (tiny_checkpoint(tmp_path / "a" / "epoch_0"), tiny_checkpoint(tmp_path / "b" / "epoch_0"))
    evaluation = EvalConfig(behaviours=("handwave",), trials=1, thumbnails=0)
    config = ExperimentConfig(checkpoints=members, ensemble=True, evaluation=evaluation, out_dir=tmp_path / "out",
                              progress=False)  # fmt: skip
    report = run_experiment(config, sim=ToySim())
    assert report["policy"] == "ensemble(a/epoch_0+b/epoch_0)"
    assert report["selection"]["members"] == [str(p) for p in members]
    assert report["selection"]["rule"].startswith("ensemble of the 2 checkpoints")
    assert report["behaviours"]["handwave"]["trials"] == 1  # one policy: one set of trials, not one per member
    with pytest.raises(CheckpointError, match="two or more"):
        run_experiment(replace(config, checkpoints=members[:1]), sim=ToySim())


@pytest.mark.usefixtures("one_torch_thread")
def test_a_walking_checkpoint_joins_the_selected_checkpoint(tmp_path: Path) -> None:
    ck, walking = tiny_checkpoint(tmp_path / "a" / "epoch_0"), tiny_checkpoint(tmp_path / "w" / "epoch_0")
    config = ExperimentConfig(checkpoints=(ck,), walking_checkpoint=walking, out_dir=tmp_path / "out", progress=False,
                              evaluation=EvalConfig(behaviours=("handwave",), trials=1, thumbnails=0))  # fmt: skip
    report = run_experiment(config, sim=ToySim())
    assert report["policy"] == "a/epoch_0 + walking w/epoch_0"
    assert report["trials"][0]["policy"] == "epoch_0+walking(w/epoch_0)"
    assert report["config"]["walking_checkpoint"] == str(walking)
    with pytest.raises(ValueError, match="walking checkpoint"):
        replace(config, policy="oracle")
    agreed = run_experiment(replace(config, walk_start_agree=0.2, out_dir=tmp_path / "agreed"), sim=ToySim())
    assert agreed["policy"] == "a/epoch_0 + walking w/epoch_0 (starts agreed at 0.2)"
    assert agreed["trials"][0]["policy"] == "epoch_0+walking(w/epoch_0)@agree0.2"
    assert agreed["config"]["walk_start_agree"] == 0.2
    with pytest.raises(ValueError, match="walk_start_agree needs a walking checkpoint"):
        replace(config, walking_checkpoint=None, walk_start_agree=0.2)
