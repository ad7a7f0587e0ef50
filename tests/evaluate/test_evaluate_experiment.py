"""``run_experiment`` end to end on the toy simulation: report files, blending, CLI errors."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import pytest

from xbg.evaluate.blending import blending_sequence
from xbg.evaluate.experiment import ExperimentConfig, expand_checkpoints, run_experiment
from xbg.evaluate.rollout import EvalConfig
from xbg.runtime.policy_spec import PolicySpec
from xbg.spec.errors import CheckpointError

from evaluate_tiny_checkpoint import tiny_checkpoint
from evaluate_torch_threads import one_torch_thread  # noqa: F401
from evaluate_toy_sim import ToySim


def test_experiment_writes_report_with_blending(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    config = ExperimentConfig(
        baseline="always_wave",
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
    assert on_disk["config"]["baseline"] == "always_wave" and on_disk["config"]["policy"] is None
    assert on_disk["config"]["gate"]["walk_deadband_on"] == "command" and "walk_deadband" in on_disk["config"]["gate"]["protections"]
    assert "chained interactions" in (tmp_path / "eval_report.html").read_text()
    # The console lists each failed trial with the simulator's account of it.
    seed = report["trials"][-1]["seed"]
    assert f"  idle seed {seed}: false_trigger: the right shoulder rose past -0.8 rad at step" in capsys.readouterr().out


def test_expand_checkpoints(tmp_path: Path) -> None:
    for epoch in ("epoch_10", "epoch_9", "last"):
        (tmp_path / "run" / epoch).mkdir(parents=True)
        (tmp_path / "run" / epoch / "checkpoint.json").write_text("{}")
    found = expand_checkpoints((tmp_path / "run", tmp_path / "run" / "epoch_9"))
    # Epoch order; last/ left out.
    assert [p.name for p in found] == ["epoch_9", "epoch_10", "epoch_9"]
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
    # Three toy seconds: 2.5 s of warm-up and schedule, then no untrained net raises the arm that far.
    assert all(r["rates"] == {"handwave": 0.0} for r in measured)
    assert report["checkpoints"] == [str(p) for _, p in ablation]
    out = capsys.readouterr().out
    assert "RGB-D (paper, 30 trials)" in out and "Depth (sim, 1 trials)" in out


@pytest.mark.usefixtures("one_torch_thread")
def test_a_policy_file_is_evaluated_and_named_by_its_hash(tmp_path: Path) -> None:
    ck, walking = tiny_checkpoint(tmp_path / "a" / "epoch_0"), tiny_checkpoint(tmp_path / "w" / "epoch_0")
    policy = tmp_path / "policy.json"
    sha = PolicySpec(checkpoint=ck, walking_checkpoint=walking, walk_start_agree=0.2, schedule="now").write(policy)
    config = ExperimentConfig(policy=policy, out_dir=tmp_path / "out", progress=False,
                              evaluation=EvalConfig(behaviours=("handwave",), trials=1, thumbnails=0))  # fmt: skip
    report = run_experiment(config, sim=ToySim())
    assert report["policy"] == f"a/epoch_0 + walking w/epoch_0 (agree 0.2) [policy {sha[:12]}]"
    assert report["trials"][0]["policy"] == "a/epoch_0 + walking w/epoch_0 (agree 0.2)"
    assert report["config"]["policy_sha256"] == sha and report["config"]["policy"] == str(policy)
    assert report["config"]["policy_spec"]["schedule"] == "now"  # the file's, not the config's default
    assert report["checkpoints"] == [str(ck.resolve())]
    with pytest.raises(ValueError, match="exactly one"):
        replace(config, baseline="oracle")
    with pytest.raises(ValueError, match="exactly one"):
        ExperimentConfig()


@pytest.mark.usefixtures("one_torch_thread")
def test_the_scenes_have_the_depth_the_network_was_trained_on(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    sensed = tiny_checkpoint(tmp_path / "sensed" / "epoch_0", depth_models=["realsense"])
    unrecorded = tiny_checkpoint(tmp_path / "old" / "epoch_0")
    mixed = tiny_checkpoint(tmp_path / "mixed" / "epoch_0", depth_models=["exact", "realsense"])
    evaluation = EvalConfig(behaviours=("handwave",), trials=1, thumbnails=0)

    def depth_of(checkpoint: Path, depth_model: str | None = None) -> str:
        config = ExperimentConfig(checkpoints=(checkpoint,), out_dir=tmp_path / "out", progress=False,
                                  evaluation=evaluation, depth_model=depth_model)  # fmt: skip
        return run_experiment(config, sim=ToySim())["config"]["depth_model"]

    assert depth_of(sensed) == "realsense"
    assert "[eval] depth model: realsense (as the network's demonstrations)" in capsys.readouterr().out
    assert depth_of(sensed, "exact") == "exact"  # asked for: a network tried on another sensor
    assert depth_of(unrecorded) == "exact" and depth_of(mixed) == "exact"
    assert "(the network records none)" in capsys.readouterr().out
    with pytest.raises(ValueError, match="unknown depth model 'kinect'"):
        ExperimentConfig(checkpoints=(sensed,), depth_model="kinect")


def test_a_changed_checkpoint_is_refused_by_its_policy_file(tmp_path: Path) -> None:
    ck = tiny_checkpoint(tmp_path / "a" / "epoch_0")
    policy = tmp_path / "policy.json"
    PolicySpec(checkpoint=ck).write(policy)
    tiny_checkpoint(ck, seed=1)  # retrained in place: another manifest
    config = ExperimentConfig(policy=policy, out_dir=tmp_path / "out", progress=False,
                              evaluation=EvalConfig(behaviours=("handwave",), trials=1, thumbnails=0))  # fmt: skip
    with pytest.raises(CheckpointError, match="checkpoint changed since"):
        run_experiment(config, sim=ToySim())
