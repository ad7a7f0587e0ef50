"""The `xbg train`, `xbg model summary` and `xbg augment-preview` commands end to end."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from train_tiny_data import make_dataset
from xbg.cli.main import main
from xbg.model.checkpoint import load_checkpoint
from xbg.train.config import TrainConfig
from xbg.train.state import load_train_state

CONFIGS = Path(__file__).resolve().parents[2] / "configs"


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    # 2 episodes x 80 frames: 5 windows each with the paper's 16-step, stride-3, 10-step-lookahead geometry.
    return make_dataset(tmp_path_factory.mktemp("cli") / "ds", n_episodes=2, n_frames=80, size=64)


def test_train_small_preset_one_epoch(dataset: Path, tmp_path: Path) -> None:
    run = tmp_path / "run"
    code = main(["train", "--config", str(CONFIGS / "small.yaml"), "--dataset", str(dataset), "--out", str(run),
                 "--epochs", "1", "--batch-size", "4", "--val-fraction", "0.5", "--no-progress", "--precision", "fp32",
                 "--set", "model.chunk_steps=5", "--set", "window.depth_clamp_mm=5000"])
    assert code == 0
    loaded = load_checkpoint(run / "epoch_0")
    assert loaded.config.preset == "small" and loaded.info["summary"]["feature_cache"] is True
    assert loaded.info["summary"]["resized_to"] == 96
    assert load_train_state(run / "last").position.epoch == 1
    # The settings reach the network and the checkpoint's window geometry.
    assert loaded.config.chunk_steps == 5 and loaded.info["window"]["depth_clamp_mm"] == 5000.0
    # RUN/policy.json: what xbg eval --policy and xbg run --policy take, pinned to the newest epoch.
    from xbg.runtime.policy_spec import load_policy

    policy = load_policy(run).spec
    assert policy.checkpoint == (run / "epoch_0").resolve() and policy.walking_checkpoint is None
    assert policy.schedule == "due"
    # The same --out again: refused in one line, the run kept; --overwrite replaces it.
    again = ["train", "--config", str(CONFIGS / "small.yaml"), "--dataset", str(dataset), "--out", str(run),
             "--epochs", "1", "--batch-size", "4", "--val-fraction", "0.5", "--no-progress", "--precision", "fp32"]
    weights = (run / "epoch_0" / "model.safetensors").read_bytes()
    assert main(again) == 2 and (run / "epoch_0" / "model.safetensors").read_bytes() == weights
    assert main([*again, "--overwrite"]) == 0 and load_checkpoint(run / "epoch_0").config.chunk_steps == 10


def test_paper_config_without_weights_file_is_a_clear_error(dataset: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["train", "--config", str(CONFIGS / "paper.yaml"), "--dataset", str(dataset), "--out",
                 str(tmp_path / "run"), "--max-steps", "1", "--no-progress"])
    assert code == 2
    assert "xbg weights import yolov8n.pt" in capsys.readouterr().out


def test_model_summary_prints_the_paper_counts(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["model", "summary", "--variant", "rgb"]) == 0
    out = capsys.readouterr().out
    assert "10,127,384" in out and "1,272,656" in out and "GFLOPs per frame" in out


def test_augment_preview_writes_a_grid(dataset: Path, tmp_path: Path) -> None:
    out = tmp_path / "grid.png"
    assert main(["augment-preview", str(dataset), str(out), "--frames", "3", "--rows", "2"]) == 0
    grid = np.asarray(Image.open(out))
    assert grid.shape == (3 * 64, 3 * 64, 3) and grid.dtype == np.uint8


def test_keep_failed_demos_flag_reaches_the_config() -> None:
    from xbg.cli.main import build_parser
    from xbg.cli.train import overrides_from_args
    from xbg.train.config import load_config

    parser = build_parser()
    assert load_config(None, overrides_from_args(parser.parse_args(["train"]))).skip_failed_demos is True
    kept = load_config(None, overrides_from_args(parser.parse_args(["train", "--keep-failed-demos"])))
    assert kept.skip_failed_demos is False


def test_walk_weight_flag_reaches_the_config() -> None:
    from xbg.cli.main import build_parser
    from xbg.cli.train import overrides_from_args
    from xbg.train.config import load_config

    parser = build_parser()
    assert load_config(None, overrides_from_args(parser.parse_args(["train"]))).walk_weight == 1.0
    walking = load_config(None, overrides_from_args(parser.parse_args(["train", "--walk-weight", "4"])))
    assert walking.walk_weight == 4.0


def _parsed(*argv: str) -> TrainConfig:
    from xbg.cli.main import build_parser
    from xbg.cli.train import overrides_from_args
    from xbg.train.config import load_config

    args = build_parser().parse_args(["train", *argv])
    return load_config(args.config, overrides_from_args(args))


def test_every_setting_is_reachable_with_set() -> None:
    config = _parsed("--config", str(CONFIGS / "small.yaml"), "--set", "lr=1e-4", "--set", "max_steps=null",
                     "--set", "model.variant=depth", "--set", "model.depth_channels=[4,4,4,4,4,4,8]",
                     "--set", "model.backbone.trainable=true", "--set", "window.steps=8", "--set", "augment.p=0",
                     "--set", "feature_cache_dir=/tmp/features", "--epochs", "3", "--set", "epochs=4")
    assert config.lr == 1e-4 and config.max_steps is None and config.epochs == 4  # --set after the flags
    assert config.model.variant == "depth" and config.model.depth_channels == (4, 4, 4, 4, 4, 4, 8)
    assert config.model.backbone.trainable and config.model.chunk_steps == 10  # the rest of small.yaml stays
    assert config.window.steps == 8 and config.augment.p == 0.0 and isinstance(config.augment.p, float)
    assert config.feature_cache_dir == "/tmp/features"


@pytest.mark.parametrize(("setting", "message"), [
    ("epoch=2", "unknown keys \\['epoch'\\]"),
    ("model.chunk=2", "section 'model': unknown keys"),
    ("epochs=two", "train.epochs must be int"),
    ("lr=fast", "train.lr must be float"),
    ("model.backbone.trainable=1", "model.backbone.trainable must be bool"),
    ("precision=fp16", "train.precision must be one of"),
    ("loss=l1", "removed after tag experiments-2026-12-23"),
    ("epochs.x=1", "train.epochs must be int"),
])  # fmt: skip
def test_an_unknown_key_or_a_bad_value_is_a_clear_error(setting: str, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        _parsed("--set", setting)


def test_a_malformed_set_is_refused_by_the_parser(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        _parsed("--set", "epochs")
    assert "expected KEY=VALUE" in capsys.readouterr().err


def test_a_bad_setting_exits_with_code_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["train", "--dataset", "ds", "--set", "model.chunk=2"]) == 2
    assert "unknown keys ['chunk']" in capsys.readouterr().out
