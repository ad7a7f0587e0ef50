"""Checkpoints: a directory of ``model.safetensors`` + ``checkpoint.json`` + ``manifest.json``.

``checkpoint.json`` holds the model config, the normaliser statistics, the input/output
feature names in order, the robot spec name, the code version, the epoch, the episode split
and a training summary. Loading verifies the manifest first, never unpickles anything
(safetensors only), checks every tensor is finite and that the names match the robot spec:
a mismatch is an error, never a silent identity normaliser.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from xbg import __version__
from xbg.dataset.stats import NormStats
from xbg.model.config import ModelConfig
from xbg.model.manifest import verify_manifest, write_dir_atomic
from xbg.model.xbg_net import XBGNet
from xbg.spec.errors import CheckpointError, DataError
from xbg.spec.robot import RobotSpec, robot_spec

MODEL_FILE = "model.safetensors"
INFO_FILE = "checkpoint.json"
CHECKPOINT_FORMAT = "xbg-checkpoint-1"


@dataclass(frozen=True, kw_only=True)
class LoadedCheckpoint:
    """A verified checkpoint: ``model`` is in eval mode on the requested device."""

    model: XBGNet
    config: ModelConfig
    stats: NormStats
    info: dict[str, Any]
    path: Path


def tensors_to_bytes(tensors: dict[str, torch.Tensor]) -> bytes:
    from safetensors.torch import save

    return save({k: v.detach().to("cpu").contiguous() for k, v in tensors.items()})


def bytes_to_tensors(data: bytes, *, source: Path) -> dict[str, torch.Tensor]:
    """Parse safetensors bytes; a pickle or torch.save zip is refused before any parsing."""
    from safetensors import SafetensorError
    from safetensors.torch import load

    # safetensors: u64 little-endian header length, then a JSON header starting with "{".
    header_len = int.from_bytes(data[:8], "little") if len(data) >= 9 else -1
    if not (0 < header_len <= len(data) - 8 and data[8:9] == b"{"):
        looks_like = "a pickle / torch.save file" if data[:1] == b"\x80" or data[:2] == b"PK" else "not safetensors"
        raise CheckpointError(f"{source}: {looks_like}; only safetensors is accepted (never unpickled)")
    try:
        return load(data)
    except (SafetensorError, ValueError, RuntimeError) as exc:
        raise CheckpointError(f"{source}: not a valid safetensors file ({exc})") from None


def checkpoint_files(
    model: XBGNet,
    *,
    stats: NormStats,
    spec: RobotSpec,
    epoch: int,
    train_episodes: list[str],
    val_episodes: list[str],
    summary: dict[str, Any],
    window: dict[str, Any] | None = None,
) -> dict[str, bytes]:
    """The file contents of a checkpoint directory (without the manifest).

    ``window`` is the training window geometry (``WindowConfig`` as plain data: steps,
    stride, lookahead_steps, depth_clamp_mm); the runner takes it from here, so a network is
    always streamed with the geometry it was trained on.
    """
    info = {
        "format": CHECKPOINT_FORMAT,
        "code_version": __version__,
        "robot": spec.name,
        "model": model.config.to_json(),
        "stats": stats.to_json(),
        "input_names": list(spec.state_names),
        "output_names": list(spec.target_names),
        "epoch": epoch,
        "train_episodes": list(train_episodes),
        "val_episodes": list(val_episodes),
        "summary": summary,
    }
    if window is not None:
        info["window"] = dict(window)
    return {
        MODEL_FILE: tensors_to_bytes(model.state_dict()),
        INFO_FILE: (json.dumps(info, indent=2) + "\n").encode(),
    }


def save_checkpoint(path: Path, model: XBGNet, **kwargs: Any) -> Path:
    """Write an evaluable checkpoint directory atomically (keyword args as ``checkpoint_files``)."""
    return write_dir_atomic(Path(path), checkpoint_files(model, **kwargs))


def _check_names(info: dict[str, Any], stats: NormStats, spec: RobotSpec, source: Path) -> None:
    if info.get("robot") != spec.name:
        raise CheckpointError(f"{source}: trained for robot {info.get('robot')!r}, expected {spec.name!r}")
    checks = (
        ("input_names", tuple(info.get("input_names", ())), spec.state_names),
        ("output_names", tuple(info.get("output_names", ())), spec.target_names),
        ("stats.names", stats.names, spec.state_names),
    )
    for what, got, expected in checks:
        if got != expected:
            raise CheckpointError(f"{source}: {what} do not match robot {spec.name!r}: got {got}, expected {expected}")


def read_verified_tensors(root: Path, name: str) -> dict[str, torch.Tensor]:
    """Tensors of ``root/name`` (manifest already verified), all required to be finite."""
    tensors = bytes_to_tensors((root / name).read_bytes(), source=root / name)
    for key, value in tensors.items():
        if value.is_floating_point() and not torch.isfinite(value).all():
            raise CheckpointError(f"{root / name}: tensor {key!r} has NaN or Inf values")
    return tensors


def load_checkpoint(
    path: Path, *, expected_spec: RobotSpec | None = None, device: str | torch.device = "cpu"
) -> LoadedCheckpoint:
    """Verify and load a checkpoint directory.

    Args:
        path: the checkpoint directory.
        expected_spec: the robot the caller drives; default: the spec named in the checkpoint.
        device: where the model is placed.

    Raises:
        CheckpointError: any corruption, pickle, non-finite tensor, bad statistics or name mismatch.
    """
    root = Path(path)
    verify_manifest(root, required=(MODEL_FILE, INFO_FILE))
    try:
        info = json.loads((root / INFO_FILE).read_text())
    except ValueError as exc:
        raise CheckpointError(f"{root / INFO_FILE}: invalid JSON ({exc})") from None
    if info.get("format") != CHECKPOINT_FORMAT:
        raise CheckpointError(f"{root / INFO_FILE}: format {info.get('format')!r}, expected {CHECKPOINT_FORMAT!r}")
    try:
        stats = NormStats.from_json(info["stats"])
    except (KeyError, DataError) as exc:
        raise CheckpointError(f"{root / INFO_FILE}: bad normaliser statistics ({exc})") from None
    try:
        spec = expected_spec if expected_spec is not None else robot_spec(info["robot"])
    except (KeyError, ValueError) as exc:
        raise CheckpointError(f"{root / INFO_FILE}: unknown robot ({exc})") from None
    _check_names(info, stats, spec, root)
    config = ModelConfig.from_json(info["model"])
    # The weights are in model.safetensors; the backbone file used at training time is not needed.
    build = ModelConfig.from_json({**config.to_json(), "backbone": {**config.to_json()["backbone"], "weights": None}})
    model = XBGNet(build)
    state = read_verified_tensors(root, MODEL_FILE)
    try:
        model.load_state_dict(state, strict=True)
    except RuntimeError as exc:
        raise CheckpointError(f"{root / MODEL_FILE}: weights do not fit the config ({exc})") from None
    model.to(device).eval()
    return LoadedCheckpoint(model=model, config=config, stats=stats, info=info, path=root)


__all__ = ["LoadedCheckpoint", "load_checkpoint", "save_checkpoint"]
