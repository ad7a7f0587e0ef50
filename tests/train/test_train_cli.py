"""The `xbg train`, `xbg model summary` and `xbg augment-preview` commands end to end."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from train_tiny_data import make_dataset
from xbg.cli.main import main
from xbg.model.checkpoint import load_checkpoint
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
                 "--average-last-epochs", "2"])
    assert code == 0
    loaded = load_checkpoint(run / "epoch_0")
    assert loaded.config.preset == "small" and loaded.info["summary"]["feature_cache"] is True
    assert loaded.info["summary"]["resized_to"] == 96
    assert load_train_state(run / "last").position.epoch == 1
    # The flag reaches the loop; a 1-epoch run's "average" is that epoch.
    assert load_checkpoint(run / "average").info["summary"]["averaged"] == ["epoch_0"]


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
