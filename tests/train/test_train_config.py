"""Training config: YAML + overrides, resolved-config round trip, unknown keys refused."""

from __future__ import annotations

from pathlib import Path

import pytest

from xbg.model.config import ModelConfig
from xbg.train.config import TrainConfig, load_config

CONFIGS = Path(__file__).resolve().parents[2] / "configs"


def test_paper_defaults() -> None:
    config = load_config(CONFIGS / "paper.yaml")
    assert (config.lr, config.batch_size, config.epochs) == (3e-4, 64, 20)
    assert config.model.preset == "paper" and config.model.image_size == 224
    assert config.augment.enabled and config.augment.p == 0.3
    assert not config.uses_feature_cache  # augmentation on: backbone inputs change every time


def test_overrides_are_nested_and_round_trip(tmp_path: Path) -> None:
    config = load_config(CONFIGS / "small.yaml", {"epochs": 2, "model": {"variant": "rgb", "backbone": {"bn": "train"}}})
    assert config.model.variant == "rgb" and config.model.backbone.bn == "train" and config.epochs == 2
    assert config.model.image_size == 96
    assert TrainConfig.from_json(config.to_json()) == config
    custom = TrainConfig(model=ModelConfig(preset="custom", image_size=64, hidden=16))
    assert TrainConfig.from_json(custom.to_json()) == custom


def test_unknown_keys_are_errors(tmp_path: Path) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text("epochs: 2\nlearning_rate: 0.1\n")
    with pytest.raises(ValueError, match="learning_rate"):
        load_config(path)
    with pytest.raises(ValueError, match="unknown preset"):
        load_config(None, {"model": {"preset": "smal"}})
