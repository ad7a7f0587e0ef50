"""Training configuration: one frozen dataclass composed of the model, window and augmentation
configs, read from a YAML file (plain data, no code) with command-line overrides on top.

Defaults are the paper's: Adam, lr 3e-4, batch 64, 20 epochs, MSE on z-scored targets.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from xbg.model.backbone import BackboneConfig
from xbg.model.config import RETIRED as RETIRED_MODEL
from xbg.model.config import ModelConfig, model_preset
from xbg.train.augment import AugmentConfig
from xbg.windows.dataset import WindowConfig

RETIRED: dict[str, Any] = {"loss": "mse", "state_dropout": 0.0, "average_last_epochs": 0, "walk_branch_weight": None,
                           "lr_schedule": "constant"}
"""Settings removed after the experiments of tag ``experiments-2026-12-23``, at the value that
ran unless asked otherwise (None: any value; it counted only with the model's ``walk_branch``).
A config or resumable run that records one at that value loads; one that asks for the option
is refused (that tag's code runs it)."""


@dataclass(frozen=True, kw_only=True)
class TrainConfig:
    """Everything ``xbg.train.loop.train`` needs.

    Args:
        dataset: episode dataset directory.
        out: run directory (``epoch_<k>/`` checkpoints, ``last/`` resumable state, metrics).
        model, window, augment: component configs (``window``: the one window geometry, recorded
            in every checkpoint).
        epochs, batch_size, lr: paper defaults 20, 64, 3e-4 (batch = windows per process).
        val_fraction: share of episodes held out for validation (split by episode).
        skip_failed_demos: leave out the episodes whose metadata records a failed
            demonstration (``xbg.windows.dataset.failed_demonstrations``: the simulator's
            scripted operator missed its own predicates), so the network is not taught the
            miss; the ids left out are listed in ``config.json`` and the checkpoint.
        split_seed: seeds the validation split alone, so networks trained with several
            ``seed``s learn from the same episodes (a seed's spread is then the training's).
        seed: seeds the model init, the sampler, dropout and augmentation.
        precision: "auto" = bf16 autocast where the device supports it, else fp32.
        channels_last: NHWC convolutions.
        compile: wrap the model in ``torch.compile``.
        feature_cache: "auto" caches per-frame backbone features when the backbone is a fixed
            function (frozen, BN eval) and augmentation is off; "off" recomputes them.
        cache_dtype: storage type of cached features (float32 keeps the loss identical).
        feature_cache_dir: optional directory where the cache is saved after the first epoch
            and loaded at start (keyed by the backbone weights), shared between runs.
        device: "auto" (cuda if available), "cpu" or "cuda".
        num_workers: DataLoader worker processes.
        group_windows: windows per run of stride-apart neighbours in the shuffle (1 = the
            paper's plain shuffle). Runs share frames, and each distinct frame of a batch is
            encoded once, so 8 cuts the CNN work per window ~5x; every window is still seen
            once per epoch, but a batch holds ``batch_size / group_windows`` independent runs.
        state_noise: standard deviation, in z-score units, of Gaussian noise added to every
            frame's proprioceptive input (0 = the paper): the network meets fed-back states
            off the demonstrated ones, as it does closed loop, and must answer from what it
            sees rather than continue its own motion (the copycat shortcut).
        keyframe_weight: strength of the keyframe weighting (``xbg.train.keyframes``; 0 =
            the paper's plain MSE): windows whose target the state's own extrapolation misses
            weigh more, against the same copycat shortcut.
        walk_weight: weight of each walking value in the loss relative to a joint (1 = the
            paper's plain mean over the 24 outputs; the weights are rescaled to mean 1, so
            the loss keeps its scale). The three walking values are 1/8 of the loss at 1 and
            have the largest validation error (z-units) of the output groups.
        behaviour_weight: weight of an auxiliary loss (0 = the paper's MSE alone): the
            cross-entropy of naming each frame's behaviour from its fused image features
            (needs ``model.behaviour_classes``), so the image branch must encode what the
            person asks for rather than leave the decision to the robot's own state.
        in_memory_gb: decode the images into RAM when they take at most this many GB
            (training + validation episodes), else stream them from disk.
        max_steps: stop (and save ``last/``) after this many optimiser steps in total.
        progress, tensorboard: tqdm bar and TensorBoard event files.
    """

    dataset: str = ""
    out: str = "runs/xbg"
    model: ModelConfig = ModelConfig()
    window: WindowConfig = WindowConfig()
    augment: AugmentConfig = AugmentConfig()
    epochs: int = 20
    batch_size: int = 64
    lr: float = 3e-4
    val_fraction: float = 0.2
    skip_failed_demos: bool = True
    split_seed: int = 0
    seed: int = 0
    precision: Literal["auto", "fp32", "bf16"] = "auto"
    channels_last: bool = True
    compile: bool = False
    feature_cache: Literal["auto", "off"] = "auto"
    cache_dtype: Literal["float32", "bfloat16", "float16"] = "float32"
    feature_cache_dir: str | None = None
    device: str = "auto"
    num_workers: int = 0
    group_windows: int = 1
    in_memory_gb: float = 4.0
    state_noise: float = 0.0
    keyframe_weight: float = 0.0
    walk_weight: float = 1.0
    behaviour_weight: float = 0.0
    max_steps: int | None = None
    progress: bool = True
    tensorboard: bool = True

    def __post_init__(self) -> None:
        if self.epochs < 1 or self.batch_size < 1 or self.lr <= 0:
            raise ValueError(f"need epochs >= 1, batch_size >= 1, lr > 0; got {self.epochs}, {self.batch_size}, {self.lr}")
        if not self.state_noise >= 0:  # refuses NaN too
            raise ValueError(f"state_noise must be >= 0, got {self.state_noise}")
        if self.keyframe_weight < 0:
            raise ValueError(f"keyframe_weight must be >= 0, got {self.keyframe_weight}")
        if self.walk_weight <= 0:
            raise ValueError(f"walk_weight must be > 0, got {self.walk_weight}")
        if self.behaviour_weight < 0 or (self.behaviour_weight > 0 and self.model.behaviour_classes == 0):
            raise ValueError(f"behaviour_weight must be >= 0 and needs model.behaviour_classes > 0, got "
                             f"{self.behaviour_weight} with {self.model.behaviour_classes} classes")
        if self.group_windows < 1 or self.in_memory_gb < 0:
            raise ValueError(f"need group_windows >= 1 and in_memory_gb >= 0, got {self.group_windows}, {self.in_memory_gb}")
        if self.precision not in ("auto", "fp32", "bf16"):
            raise ValueError(f"precision must be auto, fp32 or bf16, got {self.precision!r}")
        if self.feature_cache not in ("auto", "off"):
            raise ValueError(f"feature_cache must be auto or off, got {self.feature_cache!r}")

    @property
    def uses_feature_cache(self) -> bool:
        return (
            self.feature_cache == "auto"
            and self.model.uses_rgb
            and self.model.backbone.frozen_bn
            and not self.augment.enabled
        )

    def to_json(self) -> dict[str, Any]:
        obj = dataclasses.asdict(self)
        obj["model"] = self.model.to_json()
        return obj

    @classmethod
    def from_json(cls, obj: dict[str, Any]) -> TrainConfig:
        return config_from_dict(obj)

    def replace(self, **changes: Any) -> TrainConfig:
        return dataclasses.replace(self, **changes)


def _section(section: str, obj: Any, cls: type, retired: dict[str, Any] | None = None) -> dict[str, Any]:
    """``obj``'s settings for dataclass ``cls``, each checked against its field's type (ints
    given for floats become floats, lists for tuples become tuples); ValueError names the
    ``section`` of an unknown key, a bad value, or a ``retired`` setting asked for."""
    if not isinstance(obj, dict):
        raise ValueError(f"config section {section!r} must be a mapping, got {obj!r}")
    retired = retired or {}
    asked = sorted(k for k, off in retired.items() if k in obj and off is not None and obj[k] != off)
    if asked:
        raise ValueError(f"config section {section!r}: {asked} were removed after tag experiments-2026-12-23 "
                         "(that tag's code still runs them)")
    hints = typing.get_type_hints(cls)
    known = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(obj) - known - set(retired))
    if unknown:
        raise ValueError(f"config section {section!r}: unknown keys {unknown}; known: {sorted(known)}")
    return {k: _typed(f"{section}.{k}", v, hints[k]) for k, v in obj.items() if k in known}


def _typed(key: str, value: Any, hint: Any) -> Any:
    """``value`` as a setting of type ``hint``; ValueError when it is not one."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (types.UnionType, typing.Union):  # X | None
        if value is None and type(None) in args:
            return None
        (inner,) = [a for a in args if a is not type(None)]
        return _typed(key, value, inner)
    if origin is Literal:
        if value not in args:
            raise ValueError(f"{key} must be one of {list(args)}, got {value!r}")
        return value
    if origin is tuple:  # tuple[int, ...]
        if not isinstance(value, list | tuple):
            raise ValueError(f"{key} must be a list, got {value!r}")
        return tuple(_typed(key, v, args[0]) for v in value)
    if hint is float and type(value) is int:
        return float(value)
    if isinstance(hint, type) and type(value) is not hint and not dataclasses.is_dataclass(hint):
        raise ValueError(f"{key} must be {hint.__name__}, got {value!r}")
    return value


def _model_from_dict(obj: dict[str, Any]) -> ModelConfig:
    args = _section("model", obj, ModelConfig, RETIRED_MODEL)
    preset = args.pop("preset", "paper")
    args["backbone"] = BackboneConfig(**_section("model.backbone", obj.get("backbone", {}), BackboneConfig))
    if preset == "custom":  # every field given explicitly (e.g. a resolved config)
        return ModelConfig(preset=preset, **args)
    return model_preset(preset, **args)


def config_from_dict(obj: dict[str, Any]) -> TrainConfig:
    """Build a ``TrainConfig`` from nested plain data (YAML or JSON); unknown keys, values of the
    wrong type and retired settings asked for are ValueErrors naming the key."""
    args = _section("train", obj, TrainConfig, RETIRED)
    if "model" in obj:
        args["model"] = _model_from_dict(obj["model"])
    if "window" in obj:
        args["window"] = WindowConfig(**_section("window", obj["window"], WindowConfig))
    if "augment" in obj:
        args["augment"] = AugmentConfig(**_section("augment", obj["augment"], AugmentConfig))
    return TrainConfig(**args)


def load_config(path: Path | None, *overrides: dict[str, Any]) -> TrainConfig:
    """Read a YAML config (or the defaults when ``path`` is None) and apply nested ``overrides``,
    one after another.

    ``overrides`` use the same nesting, e.g. ``{"epochs": 2, "model": {"variant": "rgb"}}``.
    """
    import yaml

    base: dict[str, Any] = {}
    if path is not None:
        loaded = yaml.safe_load(Path(path).read_text())
        if not isinstance(loaded, dict):
            raise ValueError(f"{path}: expected a mapping at the top level")
        base = loaded
    for changes in overrides:
        base = _merged(base, changes)
    return config_from_dict(base)


def _merged(base: dict[str, Any], overrides: dict[str, Any]) -> dict[str, Any]:
    """``base`` with ``overrides`` on top, section by section (nested mappings merge)."""
    out = dict(base)
    for key, value in overrides.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merged(out[key], value)
        else:
            out[key] = value
    return out
