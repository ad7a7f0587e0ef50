"""The training loop on a tiny generated dataset: checkpoints, metrics, exact resume, cache."""

from __future__ import annotations

import csv
import json
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import torch
from safetensors.torch import load_file

from train_tiny_data import make_dataset, tiny_config
from xbg.model.checkpoint import load_checkpoint
from xbg.runtime.policy_spec import trained_depth_model
from xbg.model.manifest import write_dir_atomic
from xbg.train.augment import AugmentConfig
from xbg.dataset.reader import Dataset
from xbg.train.loop import TrainingError, depth_models, train
from xbg.train.state import load_train_state


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_dataset(tmp_path_factory.mktemp("data") / "ds")


def _weights(run: Path) -> dict[str, torch.Tensor]:
    return load_file(str(run / "last" / "model.safetensors"))


def test_two_steps_write_a_resumable_state(dataset: Path, tmp_path: Path) -> None:
    run = train(tiny_config(dataset, tmp_path / "run", max_steps=2))
    state = load_train_state(run / "last")
    assert state.position.global_step == 2 and state.position.epoch == 0 and state.position.step_in_epoch == 2
    assert (run / "config.json").is_file() and (run / "config.yaml").is_file()


def test_epochs_write_evaluable_checkpoints_and_metrics(dataset: Path, tmp_path: Path) -> None:
    run = train(tiny_config(dataset, tmp_path / "run", epochs=2, batch_size=16, tensorboard=True))
    rows = list(csv.DictReader((run / "metrics.csv").open()))
    assert [int(r["epoch"]) for r in rows] == [0, 1]
    for key in ("train_loss", "val_loss", "val_arms", "val_head_torso", "val_walk"):
        assert all(float(r[key]) >= 0 for r in rows)
    loaded = load_checkpoint(run / "epoch_1")
    assert loaded.info["epoch"] == 1
    assert loaded.info["summary"]["resized_to"] == 64 and loaded.info["summary"]["dataset_image_size"] == 32
    assert set(loaded.info["val_episodes"]).isdisjoint(loaded.info["train_episodes"])
    # A random backbone is BN-calibrated on training frames, and the statistics ship with it.
    assert loaded.info["summary"]["backbone_bn_calibrated_on_images"] > 0
    assert not torch.allclose(loaded.model.backbone.model[0].bn.running_var, torch.ones(16))
    assert (run / "epoch_0").is_dir() and any((run / "tensorboard").iterdir())


def test_a_checkpoint_records_the_depth_model_of_its_demonstrations(tmp_path: Path) -> None:
    sensed = make_dataset(tmp_path / "sensed", depth_models=("realsense", "realsense", "realsense"))
    run = train(tiny_config(sensed, tmp_path / "run"))
    assert load_checkpoint(run / "epoch_0").info["summary"]["depth_models"] == ["realsense"]
    assert trained_depth_model(run / "epoch_0") == "realsense"  # what xbg eval renders by default


def test_the_depth_models_of_mixed_and_real_episodes(tmp_path: Path) -> None:
    mixed = Dataset(make_dataset(tmp_path / "mixed", depth_models=("realsense", "exact", None)))
    assert depth_models(mixed, ["ep0", "ep1", "ep2"]) == ["exact", "realsense"]
    assert depth_models(mixed, ["ep0", "ep2"]) == ["realsense"]
    assert depth_models(mixed, ["ep2"]) == []  # a real-robot episode: the sensor's own depth
    # A simulated episode from before the record had exact depth.
    old = make_dataset(tmp_path / "old", n_episodes=1)
    meta_path = old / "episodes" / "ep0" / "meta.json"
    meta = json.loads(meta_path.read_text())
    meta_path.write_text(json.dumps({**meta, "simulator": {"engine": "mujoco"}}))
    assert depth_models(Dataset(old), ["ep0"]) == ["exact"]


def test_failed_demonstrations_are_left_out_and_listed(tmp_path: Path) -> None:
    data = make_dataset(tmp_path / "ds", n_episodes=4, failed=(2,))
    for name, skip, expected in (("skip", True, ["ep0", "ep1", "ep3"]), ("keep", False, ["ep0", "ep1", "ep2", "ep3"])):
        run = train(tiny_config(data, tmp_path / name, skip_failed_demos=skip))
        info = load_checkpoint(run / "epoch_0").info
        assert sorted(info["train_episodes"] + info["val_episodes"]) == expected
        left_out = json.loads((run / "config.json").read_text())["resolved"]["failed_demos_left_out"]
        assert left_out == info["summary"]["failed_demos_left_out"] == (["ep2"] if skip else [])


@pytest.mark.parametrize(("augment", "batch_size", "group"), [(False, 24, 1), (True, 6, 1), (False, 24, 4)])
def test_resume_after_2_steps_equals_4_uninterrupted(
    dataset: Path, tmp_path: Path, augment: bool, batch_size: int, group: int
) -> None:
    # Batch 24 -> 3 steps per epoch: the resumed run crosses an epoch end (validation, checkpoint).
    # With augmentation (its own RNG) a smaller batch keeps the test cheap. group > 1: the
    # grouped shuffle is replayed too.
    changes = {"epochs": 2, "batch_size": batch_size, "augment": AugmentConfig(enabled=augment, p=0.5),
               "group_windows": group}  # fmt: skip
    straight = train(tiny_config(dataset, tmp_path / "a", max_steps=4, **changes))
    train(tiny_config(dataset, tmp_path / "b", max_steps=2, **changes))
    resumed = train(tiny_config(dataset, tmp_path / "b", max_steps=4, **changes), resume=True)
    a, b = _weights(straight), _weights(resumed)
    assert a.keys() == b.keys()
    for key in a:
        assert torch.allclose(a[key], b[key], atol=1e-6, rtol=0), key
    assert load_train_state(resumed / "last").position.global_step == 4
    # The epoch the resume split logs the loss of all its steps, as the uninterrupted run does.
    def epoch_0_loss(run: Path) -> float:
        rows = (run / "metrics.csv").read_text().splitlines()
        header = rows[0].split(",")
        return float(next(r for r in rows[1:] if r.startswith("0,")).split(",")[header.index("train_loss")])

    if batch_size == 24:  # 3 steps an epoch: epoch 0 ends inside the resumed part
        assert epoch_0_loss(resumed) == pytest.approx(epoch_0_loss(straight), abs=1e-6)


def test_resume_with_another_config_is_refused(dataset: Path, tmp_path: Path) -> None:
    train(tiny_config(dataset, tmp_path / "run", max_steps=1))
    with pytest.raises(TrainingError, match="lr"):
        train(tiny_config(dataset, tmp_path / "run", max_steps=2, lr=1e-3), resume=True)


def _edit_saved_config(run: Path, edit: Callable[[dict[str, Any]], None]) -> None:
    """Rewrite ``run/last``'s recorded config with ``edit``, under a valid manifest."""
    last = run / "last"
    files = {p.name: p.read_bytes() for p in last.iterdir() if p.name != "manifest.json"}
    saved = json.loads(files["train_state.json"])
    edit(saved["config"])
    files["train_state.json"] = json.dumps(saved).encode()
    shutil.rmtree(last)
    write_dir_atomic(last, files)


def test_a_run_saved_before_a_setting_existed_or_moved_resumes(dataset: Path, tmp_path: Path) -> None:
    run = train(tiny_config(dataset, tmp_path / "run", max_steps=1))
    _edit_saved_config(run, lambda config: config.pop("walk_weight"))  # as written before walk_weight existed
    moved = shutil.copytree(run, tmp_path / "moved")  # and resumed in another directory
    assert load_train_state(train(tiny_config(dataset, moved, max_steps=2), resume=True) / "last").position.global_step == 2
    with pytest.raises(TrainingError, match="walk_weight"):
        train(tiny_config(dataset, moved, max_steps=3, walk_weight=4.0), resume=True)


def test_a_run_saved_with_retired_settings_resumes_only_if_they_were_off(dataset: Path, tmp_path: Path) -> None:
    run = train(tiny_config(dataset, tmp_path / "run", max_steps=1))
    off = {"loss": "mse", "state_dropout": 0.0, "average_last_epochs": 0, "walk_branch_weight": 4.0}
    _edit_saved_config(run, lambda config: config.update(off) or config["model"].update(walk_branch=False))
    assert load_train_state(train(tiny_config(dataset, run, max_steps=2), resume=True) / "last").position.global_step == 2
    _edit_saved_config(run, lambda config: config.update(state_dropout=0.3))
    with pytest.raises(TrainingError, match="state_dropout"):
        train(tiny_config(dataset, run, max_steps=3), resume=True)


def test_feature_cache_gives_the_same_training(dataset: Path, tmp_path: Path) -> None:
    # One full epoch (3 steps of 24 windows), so the on-disk cache is written after it.
    changes = {"batch_size": 24, "feature_cache_dir": str(tmp_path / "features")}
    cached_cfg = tiny_config(dataset, tmp_path / "cached", **changes)
    assert cached_cfg.uses_feature_cache
    cached = train(cached_cfg)
    assert any((tmp_path / "features").iterdir())
    from_disk = train(tiny_config(dataset, tmp_path / "from_disk", **changes))
    plain = train(tiny_config(dataset, tmp_path / "plain", batch_size=24, feature_cache="off"))
    a, b, c = _weights(cached), _weights(plain), _weights(from_disk)
    for key in a:
        assert torch.allclose(a[key], b[key], atol=1e-5, rtol=1e-4), key
        assert torch.allclose(c[key], b[key], atol=1e-5, rtol=1e-4), key


@pytest.mark.parametrize("variant", ["rgb", "depth"])
def test_ablation_variants_train(dataset: Path, tmp_path: Path, variant: str) -> None:
    base = tiny_config(dataset, tmp_path / "run")
    run = train(base.replace(model=base.model.__class__(**{**base.model.__dict__, "variant": variant}), max_steps=1))
    assert load_train_state(run / "last").position.global_step == 1


def test_keyframe_weighting_changes_the_update(dataset: Path, tmp_path: Path) -> None:
    """The weighted loss reaches the optimiser (same data, same init, different weights)."""
    plain = _weights(train(tiny_config(dataset, tmp_path / "plain", max_steps=2)))
    weighted = _weights(train(tiny_config(dataset, tmp_path / "weighted", max_steps=2, keyframe_weight=2.0)))
    assert plain.keys() == weighted.keys()
    assert any(not torch.equal(plain[k], weighted[k]) for k in plain)


def test_behaviour_loss_trains_the_image_head(dataset: Path, tmp_path: Path) -> None:
    base = tiny_config(dataset, tmp_path / "run")
    with pytest.raises(ValueError, match="behaviour_classes"):
        base.replace(behaviour_weight=0.5)
    base = base.replace(model=base.model.__class__(**{**base.model.__dict__, "behaviour_classes": 7}), max_steps=2)
    off = _weights(train(base.replace(out=str(tmp_path / "off"))))
    on = _weights(train(base.replace(out=str(tmp_path / "on"), behaviour_weight=0.5)))
    assert not torch.equal(off["behaviour_head.weight"], on["behaviour_head.weight"])
    assert not torch.equal(off["depth_cnn.layers.0.weight"], on["depth_cnn.layers.0.weight"])  # reaches the images


def test_a_directory_holding_a_run_is_refused_unless_resumed_or_overwritten(dataset: Path, tmp_path: Path) -> None:
    """Two runs never mix in one directory: the second is refused, the first kept byte for byte;
    ``overwrite`` replaces the whole run, so none of the old run's epochs remain."""
    run = train(tiny_config(dataset, tmp_path / "run", epochs=2, batch_size=16))
    before = {p: p.read_bytes() for p in run.rglob("*") if p.is_file()}
    with pytest.raises(TrainingError, match=r"holds a training run already: --resume continues it, --overwrite"):
        train(tiny_config(dataset, tmp_path / "run", epochs=1, batch_size=16))
    assert {p: p.read_bytes() for p in run.rglob("*") if p.is_file()} == before
    train(tiny_config(dataset, tmp_path / "run", epochs=1, batch_size=16), overwrite=True)
    assert sorted(p.name for p in run.glob("epoch_*")) == ["epoch_0"]
    assert json.loads((run / "config.json").read_text())["epochs"] == 1


def test_resume_of_epochs_without_last_is_refused_not_restarted(dataset: Path, tmp_path: Path) -> None:
    """``last/`` lost (a kill during its save on a system without an atomic swap): resuming
    would start at step 0 and rewrite the epochs, so it is refused and nothing is touched."""
    import shutil

    run = train(tiny_config(dataset, tmp_path / "run", epochs=2, batch_size=16))
    shutil.rmtree(run / "last")
    before = {p: p.read_bytes() for p in run.rglob("*") if p.is_file()}
    with pytest.raises(TrainingError, match="holds epochs but no last/ to resume from"):
        train(tiny_config(dataset, tmp_path / "run", epochs=2, batch_size=16), resume=True)
    assert {p: p.read_bytes() for p in run.rglob("*") if p.is_file()} == before
    assert train(tiny_config(dataset, tmp_path / "fresh", epochs=1, batch_size=16), resume=True).exists()  # nothing to resume: a start


def test_training_says_when_nothing_is_held_out_and_when_images_are_resized(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    one = make_dataset(tmp_path / "one", n_episodes=1, size=16)  # one episode: nothing to hold out; 16 px for a 64 px net
    train(tiny_config(one, tmp_path / "run", max_steps=1))
    out = capsys.readouterr().out
    assert "[train] no validation episodes: no behaviour has 2 episodes to hold one out (1 in all" in out
    assert "[train] the dataset's 16 px images are resized to the network's 64 px" in out
