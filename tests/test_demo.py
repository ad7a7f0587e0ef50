"""The one-command demo end to end at toy size: 2 idle episodes -> two networks of 2 short
epochs, each averaged -> 1 trial of their ensemble.

Idle scenes (9 s, the shortest) and 32 px images keep it fast; what is checked is that
every stage runs and hands its product to the next. The demonstrations are generated once
per module (by the demo's own stage) and copied into each demo's directory: generation
resumes, so it skips them.
"""

from __future__ import annotations

import json
import shutil
from dataclasses import replace
from pathlib import Path

import pytest

from xbg.demo import PAPER_COMMANDS, DemoConfig, generate_configs, generate_stage, run_demo

TINY = DemoConfig(
    train_behaviours=("idle",), episodes_per_behaviour=2, image_size=32, epochs=2, batch_size=64, average_last_epochs=2, ensemble=2,
    model_overrides={"hidden": 16, "depth_channels": (4, 4, 4, 4, 4, 4, 8)},
    eval_behaviours=("idle",), trials=1, workers=1, walking_network=False, progress=False,
)  # fmt: skip


@pytest.fixture(scope="module")
def tiny_dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    pytest.importorskip("mujoco")
    return generate_stage(tmp_path_factory.mktemp("demo"), TINY)


def demo_dir(tmp_path: Path, dataset: Path) -> Path:
    """A demo output directory that already holds the module's demonstrations."""
    shutil.copytree(dataset, tmp_path / "dataset")
    return tmp_path


@pytest.mark.gl
@pytest.mark.slow
def test_demo_runs_end_to_end(tmp_path: Path, tiny_dataset: Path) -> None:
    assert run_demo(demo_dir(tmp_path, tiny_dataset), TINY) == 0
    summary = json.loads((tmp_path / "demo_summary.json").read_text())
    assert set(summary["wall_time_s"]) == {"generate", "train", "eval", "total"}
    report = json.loads((tmp_path / "eval" / "eval_report.json").read_text())
    assert report["behaviours"]["idle"]["trials"] == 1
    assert report["config"]["evaluation"]["appearance"] == "heldout"
    # Each network's weight average, run as one policy.
    assert report["config"]["checkpoints"] == [str(tmp_path / "run" / "average"), str(tmp_path / "run_1" / "average")]
    assert report["config"]["ensemble"] is True and report["policy"] == "ensemble(run/average+run_1/average)"
    seeds = [json.loads((tmp_path / run / "config.json").read_text())["seed"] for run in ("run", "run_1")]
    assert seeds == [TINY.seed, TINY.seed + 1]
    assert (tmp_path / "eval" / "eval_report.html").read_text().startswith("<!DOCTYPE html>")
    episodes = sorted(p.name for p in (tmp_path / "dataset" / "episodes").iterdir())
    assert episodes == ["sim-idle-00000", "sim-idle-00001"]


@pytest.mark.gl
@pytest.mark.slow
def test_a_demo_of_several_runs_evaluates_each_network_apart_and_pools_them(tmp_path: Path, tiny_dataset: Path) -> None:
    config = replace(TINY, ensemble=1, average_last_epochs=0, runs=2)
    assert run_demo(demo_dir(tmp_path, tiny_dataset), config) == 0
    seeds = [json.loads((tmp_path / run / "config.json").read_text())["seed"] for run in ("run", "run_1")]
    assert seeds == [TINY.seed, TINY.seed + 1]
    for run in ("run", "run_1"):  # each network on its own, on the same trial
        report = json.loads((tmp_path / "eval" / run / "eval_report.json").read_text())
        assert report["checkpoints"] == [str(tmp_path / run / "epoch_1")] and report["behaviours"]["idle"]["trials"] == 1
        assert [t["seed"] for t in report["trials"]] == [905000000]
    across = json.loads((tmp_path / "eval" / "runs_summary.json").read_text())
    assert [r["run"] for r in across["runs"]] == [str(tmp_path / "run" / "epoch_1"), str(tmp_path / "run_1" / "epoch_1")]
    assert across["across"]["n_runs"] == 2 and across["across"]["pooled"]["idle"]["trials"] == 2
    summary = json.loads((tmp_path / "demo_summary.json").read_text())
    assert summary["runs"] == across and summary["report"] == str(tmp_path / "eval" / "runs_summary.json")


@pytest.mark.gl
@pytest.mark.slow
def test_a_demo_with_a_walking_network_sends_its_walking_values(tmp_path: Path, tiny_dataset: Path) -> None:
    # Two workers, as the default: both networks trained side by side, the trials in two processes.
    config = replace(TINY, ensemble=1, average_last_epochs=0, walking_network=True, workers=2,
                     eval_behaviours=("idle", "walk"))  # fmt: skip
    assert run_demo(demo_dir(tmp_path, tiny_dataset), config) == 0
    trained = {run: json.loads((tmp_path / run / "config.json").read_text()) for run in ("run", "run_walking")}
    assert [trained[r]["seed"] for r in trained] == [TINY.seed, TINY.seed]  # the same data, split and seed
    assert trained["run"]["walk_weight"] == 1.0 and trained["run_walking"]["walk_weight"] == 4.0
    report = json.loads((tmp_path / "eval" / "eval_report.json").read_text())
    assert report["config"]["checkpoints"] == [str(tmp_path / "run" / "epoch_1")]
    assert report["config"]["walking_checkpoint"] == str(tmp_path / "run_walking" / "epoch_1")
    assert report["config"]["workers"] == 2 and [t["behaviour"] for t in report["trials"]] == ["idle", "walk"]
    assert report["config"]["walk_start_agree"] == DemoConfig().walk_start_agree == 0.2
    assert report["policy"] == "run/epoch_1 + walking run_walking/epoch_1 (starts agreed at 0.2)"
    assert set(json.loads((tmp_path / "demo_summary.json").read_text())["wall_time_s"]) == {"generate", "train", "eval", "total"}


def test_several_runs_are_single_networks() -> None:
    with pytest.raises(ValueError, match="runs"):
        DemoConfig(runs=2, ensemble=2, walking_network=False)
    with pytest.raises(ValueError, match="runs"):
        DemoConfig(runs=0)


def test_chained_scenes_are_generated_after_the_single_ones_with_the_same_seed(tmp_path: Path) -> None:
    # Generating a chained scene (~60 s of footage) would triple this module's time; the
    # simulator's tests run one (tests/sim/test_expert.py) and list their jobs (test_generate.py).
    single, chained = generate_configs(tmp_path, replace(TINY, sequence_episodes=3))
    assert single.scene == "single" and single.behaviours == ("idle",) and single.episodes == 2
    assert chained == replace(single, scene="sequence", episodes=3)
    assert single.out == tmp_path / "dataset" and single.appearance == "train" and single.seed == TINY.seed
    assert generate_configs(tmp_path, TINY) == [single]
    from xbg.sim.expert import ExpertConfig

    pausing = ExpertConfig(catch_up_fraction=1.0)  # `xbg demo --operator catch_up_fraction=1`
    assert {c.operator for c in generate_configs(tmp_path, replace(TINY, operator=pausing, sequence_episodes=1))} == {pausing}


@pytest.mark.gl
@pytest.mark.slow
def test_a_demo_with_a_takeover_round_evaluates_the_network_retrained_on_the_takeovers(tmp_path: Path, tiny_dataset: Path) -> None:
    config = replace(TINY, ensemble=1, average_last_epochs=0, takeover_episodes=1)
    assert run_demo(demo_dir(tmp_path, tiny_dataset), config) == 0
    summary = json.loads((tmp_path / "demo_summary.json").read_text())
    assert set(summary["wall_time_s"]) == {"generate", "train", "takeover", "eval", "total"}
    takeover = tmp_path / "dataset" / "episodes" / "sim-takeover-idle-00000"
    assert json.loads((takeover / "meta.json").read_text())["takeover"]["policy"] == "epoch_1"  # the first network drove
    retrained = json.loads((tmp_path / "takeover" / "run" / "config.json").read_text())
    assert retrained["dataset"] == str(tmp_path / "dataset")
    report = json.loads((tmp_path / "eval" / "eval_report.json").read_text())
    assert report["config"]["checkpoints"] == [str(tmp_path / "takeover" / "run" / "epoch_1")]


@pytest.mark.gl
@pytest.mark.slow
def test_a_demo_with_the_ablation_trains_each_variant_on_the_same_data_and_evaluates_all_three(tmp_path: Path, tiny_dataset: Path) -> None:
    # Hand wave only: Table I has no idle row.
    config = replace(TINY, ensemble=1, average_last_epochs=0, ablation=True, eval_behaviours=("handwave",))
    assert run_demo(demo_dir(tmp_path, tiny_dataset), config) == 0
    for variant, run in (("rgbd", "run"), ("rgb", "rgb/run"), ("depth", "depth/run")):
        trained = json.loads((tmp_path / run / "config.json").read_text())
        assert trained["model"]["variant"] == variant and trained["seed"] == TINY.seed
        assert trained["dataset"] == str(tmp_path / "dataset")
    report = json.loads((tmp_path / "eval" / "eval_report.json").read_text())
    assert report["config"]["ablation"] == {v: str(tmp_path / run / "epoch_1") for v, run in
                                            (("rgb", "rgb/run"), ("depth", "depth/run"), ("rgbd", "run"))}
    measured = {r["variant"]: r["rates"] for r in report["ablation"]["rows"] if r["source"] == "measured"}
    assert set(measured) == {"rgb", "depth", "rgbd"} and all(set(r) == {"handwave"} for r in measured.values())
    assert report["behaviours"]["handwave"]["trials"] == 1  # the RGB-D network's own trials
    summary = json.loads((tmp_path / "demo_summary.json").read_text())
    assert "ablation" in summary["wall_time_s"] and summary["ablation"] == report["ablation"]


def test_a_walking_network_pairs_with_single_networks() -> None:
    assert DemoConfig().walking_network  # the default
    with pytest.raises(ValueError, match="walking_network=False"):
        DemoConfig(ensemble=2)
    from xbg.cli.demo import demo_config
    from xbg.cli.main import build_parser

    def parsed(*argv: str) -> DemoConfig:
        return demo_config(build_parser().parse_args(["demo", *argv]))

    assert parsed().walking_network and not parsed("--no-walking-network").walking_network
    # Single-network options turn the default off; asked for explicitly, it is refused.
    assert not parsed("--ensemble", "2").walking_network and not parsed("--ablation").walking_network
    assert parsed("--runs", "2").walking_network
    with pytest.raises(ValueError, match="walking network"):
        parsed("--takeover", "1", "--walking-network")
    assert parsed().walk_start_agree == 0.2 and parsed("--walk-start-agree", "0.1").walk_start_agree == 0.1
    assert parsed("--walk-start-agree", "0").walk_start_agree is None  # off: whenever the walking network asks


def test_the_ablation_takes_single_networks() -> None:
    with pytest.raises(ValueError, match="single networks"):
        DemoConfig(ablation=True, ensemble=2, walking_network=False)


def test_paper_commands_name_registered_subcommands() -> None:
    from xbg.cli.main import build_parser

    parser = build_parser()
    for line in PAPER_COMMANDS.splitlines():
        if line.startswith("xbg "):
            argv = line.split()[1:]
            if argv[0] in ("sim",):
                continue  # the simulator's own sub-commands are checked by its tests
            parser.parse_args(argv)  # raises SystemExit on an unknown flag


def test_the_demo_trains_what_configs_small_yaml_states() -> None:
    """`xbg train --config configs/small.yaml` reproduces the demo's training run."""
    pytest.importorskip("torch")
    from xbg.demo import train_config
    from xbg.train.config import load_config

    demo = train_config(Path("ds"), Path("out"), DemoConfig())
    yaml = load_config(Path(__file__).parents[1] / "configs" / "small.yaml", {"dataset": "ds", "out": "out/run"})
    for key in ("epochs", "batch_size", "group_windows", "lr", "lr_schedule", "keyframe_weight", "state_noise",
                "walk_branch_weight", "behaviour_weight", "average_last_epochs", "augment", "window"):
        assert getattr(demo, key) == getattr(yaml, key), key
    assert demo.model == yaml.model
