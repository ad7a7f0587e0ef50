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


def test_values_are_checked_against_the_fields_types() -> None:
    config = load_config(None, {"lr": 1, "max_steps": None, "model": {"depth_channels": [2] * 7, "variant": "rgb"}})
    assert config.lr == 1.0 and isinstance(config.lr, float)  # an int for a float is that float
    assert config.model.depth_channels == (2,) * 7  # a list for a tuple is that tuple
    for bad, match in (({"epochs": 2.5}, "train.epochs must be int"), ({"progress": "yes"}, "train.progress must be bool"),
                       ({"model": {"variant": "rgbd-x"}}, "model.variant must be one of"),
                       ({"window": {"steps": "16"}}, "window.steps must be int"),
                       ({"model": "small"}, "section 'model' must be a mapping")):  # fmt: skip
        with pytest.raises(ValueError, match=match):
            load_config(None, bad)


def test_retired_settings_load_at_the_value_that_ran_and_are_refused_otherwise() -> None:
    off = {"loss": "mse", "state_dropout": 0.0, "average_last_epochs": 0, "walk_branch_weight": 4.0,
           "model": {"walk_decision": False, "walk_branch": False}}
    assert load_config(None, off) == TrainConfig()
    for on in ({"loss": "l1"}, {"state_dropout": 0.2}, {"average_last_epochs": 3}, {"model": {"walk_branch": True}}):
        with pytest.raises(ValueError, match="removed after tag experiments-2026-12-23"):
            load_config(None, on)


def test_overrides_apply_in_order_section_by_section() -> None:
    config = load_config(CONFIGS / "small.yaml", {"model": {"backbone": {"bn": "train"}}}, {"model": {"hidden": 64}},
                         {"epochs": 2}, {"epochs": 3})
    assert config.model.backbone.bn == "train" and config.model.hidden == 64 and config.epochs == 3
    assert config.model.chunk_steps == 10 and config.model.backbone.weights is None  # the file's, kept
