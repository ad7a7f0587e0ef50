"""The one-command demo: what it trains is the training config's, and end to end at toy size
(2 idle episodes -> a network of 2 short epochs -> 1 trial).

Idle scenes (9 s, the shortest) and 32 px images keep it fast; what is checked end to end is
that every stage runs and hands its product to the next. The demonstrations are generated
once per module (by the demo's own stage) and copied into each demo's directory: generation
resumes, so it skips them.
"""

from __future__ import annotations

import json
import shutil
from dataclasses import replace
from pathlib import Path

import pytest

from xbg.demo import PAPER_COMMANDS, SMALL_CONFIG, WALKING_NETWORK, DemoConfig, generate_config, generate_stage, run_demo
from xbg.runtime.policy_spec import load_policy

TINY = DemoConfig(
    train_behaviours=("idle",), episodes_per_behaviour=2,
    train_overrides={"epochs": 2, "model": {"image_size": 32, "hidden": 16, "depth_channels": [4, 4, 4, 4, 4, 4, 8]}},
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


def trained_config(run: Path) -> dict[str, object]:
    return json.loads((run / "config.json").read_text())


@pytest.mark.gl
@pytest.mark.slow
def test_demo_runs_end_to_end(tmp_path: Path, tiny_dataset: Path) -> None:
    from xbg.demo import train_config

    assert run_demo(demo_dir(tmp_path, tiny_dataset), TINY) == 0
    summary = json.loads((tmp_path / "demo_summary.json").read_text())
    assert set(summary["wall_time_s"]) == {"generate", "train", "eval", "total"}
    assert summary["network_level"].startswith("one network: no interval over networks")
    report = json.loads((tmp_path / "eval" / "eval_report.json").read_text())
    assert report["behaviours"]["idle"]["trials"] == 1
    assert report["config"]["evaluation"]["appearance"] == "heldout"
    # What was evaluated is the policy file the demo wrote, named by its hash: what xbg run deploys.
    policy = load_policy(tmp_path / "policy.json")
    assert report["config"]["policy"] == str(tmp_path / "policy.json") == summary["policy"]
    assert report["config"]["policy_sha256"] == policy.sha256 and policy.sha256[:12] in report["policy"]
    assert report["checkpoints"] == [str(policy.spec.checkpoint)] == [str((tmp_path / "run" / "epoch_1").resolve())]
    # What trained is the training config with the demo's data, directory and seed.
    expected = train_config(tmp_path / "dataset", tmp_path, TINY).to_json()
    assert {k: v for k, v in trained_config(tmp_path / "run").items() if k != "resolved"} == expected
    assert (tmp_path / "eval" / "eval_report.html").read_text().startswith("<!DOCTYPE html>")
    episodes = sorted(p.name for p in (tmp_path / "dataset" / "episodes").iterdir())
    assert episodes == ["sim-idle-00000", "sim-idle-00001"]


@pytest.mark.gl
@pytest.mark.slow
def test_a_demo_of_several_runs_evaluates_each_network_apart_and_pools_them(tmp_path: Path, tiny_dataset: Path) -> None:
    config = replace(TINY, runs=2)
    assert run_demo(demo_dir(tmp_path, tiny_dataset), config) == 0
    assert [trained_config(tmp_path / run)["seed"] for run in ("run", "run_1")] == [TINY.seed, TINY.seed + 1]
    for run in ("run", "run_1"):  # each network on its own, on the same trial
        report = json.loads((tmp_path / "eval" / run / "eval_report.json").read_text())
        assert report["checkpoints"] == [str((tmp_path / run / "epoch_1").resolve())]
        assert report["behaviours"]["idle"]["trials"] == 1
        assert [t["seed"] for t in report["trials"]] == [905000000]
    across = json.loads((tmp_path / "eval" / "runs_summary.json").read_text())
    assert [r["run"] for r in across["runs"]] == [str((tmp_path / run / "epoch_1").resolve()) for run in ("run", "run_1")]
    assert load_policy(tmp_path / "policy_run_1.json").spec.checkpoint == (tmp_path / "run_1" / "epoch_1").resolve()
    assert across["across"]["n_runs"] == 2 and across["across"]["pooled"]["idle"]["trials"] == 2
    summary = json.loads((tmp_path / "demo_summary.json").read_text())
    assert summary["runs"] == across and summary["report"] == str(tmp_path / "eval" / "runs_summary.json")
    assert summary["network_level"] == "no interval: no spread measured"  # idle scenes only: no mean success


@pytest.mark.gl
@pytest.mark.slow
def test_a_demo_of_ensembles_evaluates_each_policy_of_the_mean_of_its_networks(tmp_path: Path, tiny_dataset: Path) -> None:
    config = replace(TINY, runs=2, ensemble=2)
    assert run_demo(demo_dir(tmp_path, tiny_dataset), config) == 0
    runs = ("run", "run_1", "run_2", "run_3")
    assert [trained_config(tmp_path / run)["seed"] for run in runs] == [TINY.seed + k for k in range(4)]
    for k, (first, second) in enumerate((("run", "run_2"), ("run_1", "run_3"))):
        spec = load_policy(tmp_path / ("policy.json" if k == 0 else "policy_run_1.json")).spec
        assert spec.checkpoint == (tmp_path / first / "epoch_1").resolve()
        assert spec.ensemble_checkpoints == ((tmp_path / second / "epoch_1").resolve(),)
        report = json.loads((tmp_path / "eval" / first / "eval_report.json").read_text())
        assert report["config"]["policy_spec"]["ensemble_checkpoints"][0]["path"] == str(spec.ensemble_checkpoints[0])
    across = json.loads((tmp_path / "eval" / "runs_summary.json").read_text())
    assert [r["run"] for r in across["runs"]] == [f"{(tmp_path / a / 'epoch_1').resolve()} + {(tmp_path / b / 'epoch_1').resolve()}"
                                                  for a, b in (("run", "run_2"), ("run_1", "run_3"))]  # fmt: skip


@pytest.mark.gl
@pytest.mark.slow
def test_a_demo_of_one_ensemble_says_it_is_one_ensemble(tmp_path: Path, tiny_dataset: Path) -> None:
    assert run_demo(demo_dir(tmp_path, tiny_dataset), replace(TINY, ensemble=2)) == 0
    spec = load_policy(tmp_path / "policy.json").spec
    assert spec.ensemble_checkpoints == ((tmp_path / "run_1" / "epoch_1").resolve(),)
    summary = json.loads((tmp_path / "demo_summary.json").read_text())
    assert summary["network_level"].startswith("one ensemble of 2 networks: no interval over ensembles")


@pytest.mark.gl
@pytest.mark.slow
def test_a_demo_with_a_walking_network_sends_its_walking_values(tmp_path: Path, tiny_dataset: Path) -> None:
    # Two workers, as the default: both networks trained side by side, the trials in two processes.
    config = replace(TINY, walking_network=True, workers=2, eval_behaviours=("idle", "walk"))
    assert run_demo(demo_dir(tmp_path, tiny_dataset), config) == 0
    trained = {run: trained_config(tmp_path / run) for run in ("run", "run_walking")}
    assert [trained[r]["seed"] for r in trained] == [TINY.seed, TINY.seed]  # the same data, split and seed
    assert trained["run"]["walk_weight"] == 1.0 and trained["run_walking"]["walk_weight"] == 4.0
    report = json.loads((tmp_path / "eval" / "eval_report.json").read_text())
    spec = load_policy(tmp_path / "policy.json").spec
    assert report["checkpoints"] == [str((tmp_path / "run" / "epoch_1").resolve())]
    assert spec.walking_checkpoint == (tmp_path / "run_walking" / "epoch_1").resolve()
    assert report["config"]["policy_spec"]["walking_checkpoint"]["path"] == str(spec.walking_checkpoint)
    on_disk = json.loads((tmp_path / "policy.json").read_text())  # relative: the directory can move
    assert on_disk["walking_checkpoint"]["path"] == "run_walking/epoch_1" and on_disk["checkpoint"]["path"] == "run/epoch_1"
    assert report["config"]["workers"] == 2 and [t["behaviour"] for t in report["trials"]] == ["idle", "walk"]
    assert spec.walk_start_agree == report["config"]["policy_spec"]["walk_start_agree"] == DemoConfig().walk_start_agree == 0.2
    assert set(json.loads((tmp_path / "demo_summary.json").read_text())["wall_time_s"]) == {"generate", "train", "eval", "total"}


@pytest.mark.gl
@pytest.mark.slow
def test_a_demo_with_the_ablation_trains_each_variant_on_the_same_data_and_seeds_and_tests_the_ordering(tmp_path: Path, tiny_dataset: Path) -> None:
    # Hand wave only: Table I has no idle row. Two networks per variant: the ordering is tested.
    config = replace(TINY, ablation=True, runs=2, eval_behaviours=("handwave",))
    assert run_demo(demo_dir(tmp_path, tiny_dataset), config) == 0
    reports = {}
    for variant, where in (("rgbd", ""), ("rgb", "rgb/"), ("depth", "depth/")):
        for k, run in enumerate(("run", "run_1")):
            trained = trained_config(tmp_path / where / run)
            assert trained["model"]["variant"] == variant and trained["seed"] == TINY.seed + k  # type: ignore[index]
            assert trained["dataset"] == str(tmp_path / "dataset")
            report = json.loads((tmp_path / "eval" / where / run / "eval_report.json").read_text())
            assert report["checkpoints"] == [str((tmp_path / where / run / "epoch_1").resolve())]
            reports[(variant, k)] = report
    seeds = {key: [t["seed"] for t in r["trials"]] for key, r in reports.items()}
    assert len(set(map(tuple, seeds.values()))) == 1  # every network on the same trial
    summary = json.loads((tmp_path / "demo_summary.json").read_text())
    saved = json.loads((tmp_path / "eval" / "ablation_summary.json").read_text())
    assert "ablation" in summary["wall_time_s"] and summary["ablation"] == saved
    measured = {r["variant"]: r["rates"] for r in saved["table"]["rows"] if r["source"] == "measured"}
    assert set(measured) == {"rgb", "depth", "rgbd"} and all(set(r) == {"handwave"} for r in measured.values())
    for variant, rates in measured.items():  # pooled over the variant's two networks
        successes = sum(reports[(variant, k)]["behaviours"]["handwave"]["successes"] for k in (0, 1))
        assert rates["handwave"] == successes / (2 * TINY.trials)
    assert [(p["higher"], p["lower"]) for p in saved["ordering"]] == [("rgbd", "rgb"), ("rgb", "depth"), ("rgbd", "depth")]
    for pair in saved["ordering"]:  # the difference of the two variants' network means, higher minus lower
        mean = {v: sum(reports[(v, k)]["behaviours"]["handwave"]["rate"] for k in (0, 1)) / 2 for v in (pair["higher"], pair["lower"])}
        assert pair["comparison"]["diff"] == pytest.approx(mean[pair["higher"]] - mean[pair["lower"]])
    assert summary["report"] == str(tmp_path / "eval" / "ablation_summary.json")


@pytest.mark.gl
@pytest.mark.slow
def test_a_relabelling_round_trains_the_network_again_on_its_own_policys_labels(tmp_path: Path, tiny_dataset: Path) -> None:
    from xbg.dataset.reader import Dataset

    config = replace(TINY, relabel_rounds=1, relabel_episodes=1, train_behaviours=("idle",))
    assert run_demo(demo_dir(tmp_path, tiny_dataset), config) == 0
    summary = json.loads((tmp_path / "demo_summary.json").read_text())
    assert {"relabel_1", "train_1"} <= set(summary["wall_time_s"])
    view = Dataset(tmp_path / "relabelled" / "run")
    relabelled = [ep for ep in view.episodes if "relabel" in ep.meta]
    # One episode of the demonstrated scene type, labelled by the first policy; the demonstrations linked.
    assert [ep.meta["behaviour"] for ep in relabelled] == ["idle"]
    assert {ep.meta["relabel"]["policy"] for ep in relabelled} == {str(tmp_path / "policy.json")}
    assert sorted(ep.episode_id for ep in view.episodes if "relabel" not in ep.meta) == ["sim-idle-00000", "sim-idle-00001"]
    # The network evaluated was trained again there, on the demonstrations and the labels.
    assert trained_config(tmp_path / "run")["dataset"] == str(tmp_path / "relabelled" / "run")
    trained_on = json.loads((tmp_path / "run" / "epoch_1" / "checkpoint.json").read_text())["train_episodes"]
    assert relabelled[0].episode_id in trained_on and len(trained_on) == 2  # one demonstration is validation


def test_the_demo_trains_its_training_config_changing_only_the_data_directory_and_seed() -> None:
    """The networks are configs/small.yaml's: the demo adds where (dataset, out), which seed,
    quiet logging, and for a walking network ``WALKING_NETWORK`` alone."""
    pytest.importorskip("torch")
    from xbg.demo import train_config
    from xbg.train.config import load_config

    ds, out = Path("ds"), Path("out")
    network = train_config(ds, out, DemoConfig())
    assert network == load_config(SMALL_CONFIG).replace(dataset="ds", out="out/run", tensorboard=False, num_workers=0)
    assert train_config(ds, out, DemoConfig(), walking=True) == network.replace(out="out/run_walking", walk_weight=4.0)
    assert WALKING_NETWORK == {"walk_weight": 4.0}
    assert train_config(ds, out, DemoConfig(), run=1) == network.replace(out="out/run_1", seed=1)
    rgb = train_config(ds, out / "rgb", DemoConfig(), variant="rgb")
    assert rgb == network.replace(out="out/rgb/run", model=replace(network.model, variant="rgb"))
    shorter = train_config(ds, out, DemoConfig(train_overrides={"epochs": 2}, max_steps=7, progress=False))
    assert shorter == network.replace(epochs=2, max_steps=7, progress=False)


def test_demonstrations_are_rendered_at_the_networks_input_size_with_the_demo_seed(tmp_path: Path) -> None:
    from xbg.sim.expert import ExpertConfig

    generate = generate_config(tmp_path, TINY)
    assert generate.image_size == 32 and DemoConfig().train_overrides == {}
    assert generate.behaviours == ("idle",) and generate.episodes == 2 and generate.seed == TINY.seed
    assert generate.out == tmp_path / "dataset" and generate.appearance == "train"
    pausing = ExpertConfig(catch_up_fraction=1.0)  # `xbg demo --operator catch_up_fraction=1`
    assert generate_config(tmp_path, replace(TINY, operator=pausing)).operator == pausing
    assert generate.depth_model == "realsense"  # the robot's sensor, by default
    assert generate_config(tmp_path, replace(TINY, depth_model="exact")).depth_model == "exact"


def test_runs_are_single_networks_and_the_ablation_has_no_walking_network_and_an_interactive_behaviour() -> None:
    with pytest.raises(ValueError, match="runs"):
        DemoConfig(runs=0)
    with pytest.raises(ValueError, match="no ensemble"):
        DemoConfig(ablation=True, walking_network=False, ensemble=2)
    with pytest.raises(ValueError, match="interactive behaviour"):
        DemoConfig(ablation=True, walking_network=False, eval_behaviours=("idle",))
    with pytest.raises(ValueError, match="walking_network=False"):
        DemoConfig(ablation=True)
    assert DemoConfig().walking_network and DemoConfig(runs=2).walking_network  # the default


@pytest.mark.gl
@pytest.mark.slow
def test_a_demo_with_a_pretrained_backbone_trains_its_networks_on_it_frozen(tmp_path: Path, tiny_dataset: Path) -> None:
    import torch
    from safetensors.torch import load_file

    from xbg.dataset.reader import Dataset
    from xbg.model.checkpoint import load_checkpoint

    config = replace(TINY, pretrain_backbone=True, pretrain_episodes=1)
    assert run_demo(demo_dir(tmp_path, tiny_dataset), config) == 0
    summary = json.loads((tmp_path / "demo_summary.json").read_text())
    assert "pretrain" in summary["wall_time_s"]
    weights = tmp_path / "backbone.safetensors"
    assert summary["config"]["backbone_weights"] == str(weights)
    randomised = Dataset(tmp_path / "randomised")
    assert [ep.meta["appearance"] for ep in randomised.episodes] == ["randomised"]
    # Both datasets were labelled and both trained the backbone; no demonstration seed was reused.
    report = json.loads((tmp_path / "backbone.safetensors.json").read_text())
    assert report["config"]["train"] == [str(tmp_path / "randomised"), str(tmp_path / "dataset")]
    demonstrations = Dataset(tmp_path / "dataset")
    assert all(ep.sim_labels() is not None for ep in (*randomised.episodes, *demonstrations.episodes))
    assert {ep.meta["seed"] for ep in randomised.episodes}.isdisjoint(ep.meta["seed"] for ep in demonstrations.episodes)
    assert trained_config(tmp_path / "run")["model"]["backbone"]["weights"] == str(weights)  # type: ignore[index]
    # The evaluated network carries the pretrained backbone unchanged: loaded, then frozen.
    model = load_checkpoint(tmp_path / "run" / "epoch_1").model
    pretrained = load_file(str(weights))
    assert all(torch.equal(model.backbone.state_dict()[k], v) for k, v in pretrained.items())


def test_the_demo_flags() -> None:
    from xbg.cli.demo import demo_config
    from xbg.cli.main import build_parser

    def parsed(*argv: str) -> DemoConfig:
        return demo_config(build_parser().parse_args(["demo", *argv]))

    assert parsed() == DemoConfig()
    assert parsed("--epochs", "2", "--episodes", "3", "--trials", "4").train_overrides == {"epochs": 2}
    assert parsed("--runs", "2").runs == 2 and parsed("--runs", "2").walking_network
    assert parsed("--seed", "12").seed == 12 and parsed().seed == 0
    assert parsed("--ensemble", "3").ensemble == 3 and parsed().ensemble == 1
    assert not parsed("--no-walking-network").walking_network
    # The ablation turns the default off; asked for explicitly with it, a walking network is refused.
    assert parsed("--ablation").ablation and not parsed("--ablation").walking_network
    with pytest.raises(ValueError, match="walking_network=False"):
        parsed("--ablation", "--walking-network")
    assert parsed().walk_start_agree == 0.2 and parsed("--walk-start-agree", "0.1").walk_start_agree == 0.1
    assert parsed("--walk-start-agree", "0").walk_start_agree is None  # off: whenever the walking network asks
    rounds = parsed("--relabel-rounds", "2", "--relabel-episodes", "3")
    assert (rounds.relabel_rounds, rounds.relabel_episodes) == (2, 3) and parsed().relabel_rounds == 0
    with pytest.raises(ValueError, match="no relabelling with the ablation"):
        parsed("--ablation", "--relabel-rounds", "1")
    assert parsed("--backbone-weights", "b.safetensors").backbone_weights == Path("b.safetensors")
    pretrain = parsed("--pretrain-backbone", "--pretrain-episodes", "5")
    assert pretrain.pretrain_backbone and pretrain.pretrain_episodes == 5 and not parsed().pretrain_backbone
    with pytest.raises(SystemExit):  # one backbone or the other
        parsed("--pretrain-backbone", "--backbone-weights", "b.safetensors")
    assert parsed("--depth-model", "exact").depth_model == "exact" and parsed().depth_model == "realsense"
    with pytest.raises(ValueError, match="unknown depth model"):
        DemoConfig(depth_model="kinect")


def test_paper_commands_name_registered_subcommands(monkeypatch: pytest.MonkeyPatch) -> None:
    import torch

    from xbg.cli.main import build_parser

    # They are a GPU machine's commands: --device cuda is checked against the machine at parse time.
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    monkeypatch.setattr(torch.cuda, "device_count", lambda: 1)
    parser = build_parser()
    for line in PAPER_COMMANDS.splitlines():
        if line.startswith("xbg "):
            argv = line.split()[1:]
            if argv[0] in ("sim",):
                continue  # the simulator's own sub-commands are checked by its tests
            parser.parse_args(argv)  # raises SystemExit on an unknown flag
