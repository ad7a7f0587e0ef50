"""Resumable training state in ``RUN/last/``: an evaluable checkpoint plus optimiser, RNG
and sampler position, as safetensors + JSON (never a pickle).

Files: ``model.safetensors`` + ``checkpoint.json`` (as any checkpoint), ``state.safetensors``
(Adam moments, torch / augmentation RNG states) and ``train_state.json`` (epoch, step in
epoch, global step, numpy / python RNG states, metric history, resolved config).
"""

from __future__ import annotations

import dataclasses
import json
import random
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from xbg.model.checkpoint import checkpoint_files, read_verified_tensors, tensors_to_bytes
from xbg.model.manifest import verify_manifest, write_dir_atomic
from xbg.spec.errors import CheckpointError

STATE_TENSORS = "state.safetensors"
STATE_JSON = "train_state.json"


@dataclass(frozen=True, kw_only=True)
class Position:
    """Where training stands: the next step is batch ``step_in_epoch`` of ``epoch``; the
    epoch's steps so far summed ``loss_sum`` (loss x windows) over ``windows`` windows, so a
    resumed epoch's ``train_loss`` is that of all its steps."""

    epoch: int
    step_in_epoch: int
    global_step: int
    loss_sum: float = 0.0
    windows: int = 0


def _optimizer_to_flat(optimizer: torch.optim.Optimizer) -> tuple[dict[str, torch.Tensor], dict[str, Any]]:
    sd = optimizer.state_dict()
    tensors: dict[str, torch.Tensor] = {}
    scalars: dict[str, Any] = {}
    for pid, entry in sd["state"].items():
        for key, value in entry.items():
            if torch.is_tensor(value):
                tensors[f"optim.{pid}.{key}"] = value
            else:
                scalars[f"{pid}.{key}"] = value
    return tensors, {"param_groups": sd["param_groups"], "scalars": scalars}


def _optimizer_from_flat(tensors: dict[str, torch.Tensor], meta: dict[str, Any]) -> dict[str, Any]:
    state: dict[int, dict[str, Any]] = {}
    for name, value in tensors.items():
        if name.startswith("optim."):
            _, pid, key = name.split(".", 2)
            state.setdefault(int(pid), {})[key] = value
    for name, value in meta["scalars"].items():
        pid, key = name.split(".", 1)
        state.setdefault(int(pid), {})[key] = value
    return {"state": state, "param_groups": meta["param_groups"]}


def save_train_state(
    path: Path,
    *,
    model: torch.nn.Module,
    optimizer: torch.optim.Optimizer,
    aug_generator: torch.Generator,
    position: Position,
    history: list[dict[str, Any]],
    config: dict[str, Any],
    checkpoint: dict[str, Any],
) -> Path:
    """Write ``path`` atomically; ``checkpoint`` holds ``checkpoint_files`` keyword args."""
    tensors, optim_meta = _optimizer_to_flat(optimizer)
    tensors["rng.torch"] = torch.get_rng_state()
    tensors["rng.augment"] = aug_generator.get_state()
    if torch.cuda.is_available() and torch.cuda.is_initialized():
        tensors["rng.cuda"] = torch.cuda.get_rng_state()
    np_state = np.random.get_state()
    meta = {
        "position": dataclasses.asdict(position),
        "optimizer": optim_meta,
        "rng_numpy": [np_state[0], np_state[1].tolist(), *np_state[2:]],
        "rng_python": json.loads(json.dumps(random.getstate())),
        "history": history,
        "config": config,
    }
    files = checkpoint_files(model, **checkpoint)  # type: ignore[arg-type]
    files[STATE_TENSORS] = tensors_to_bytes(tensors)
    files[STATE_JSON] = (json.dumps(meta, indent=1) + "\n").encode()
    return write_dir_atomic(Path(path), files)


@dataclass(frozen=True, kw_only=True)
class TrainState:
    model_state: dict[str, torch.Tensor]
    optimizer_state: dict[str, Any]
    position: Position
    history: list[dict[str, Any]]
    config: dict[str, Any]
    rng: dict[str, Any]


def load_train_state(path: Path) -> TrainState:
    """Read and verify ``RUN/last/``. Raises ``CheckpointError`` on any corruption."""
    root = Path(path)
    verify_manifest(root, required=("model.safetensors", STATE_TENSORS, STATE_JSON))
    try:
        meta = json.loads((root / STATE_JSON).read_text())
    except ValueError as exc:
        raise CheckpointError(f"{root / STATE_JSON}: invalid JSON ({exc})") from None
    tensors = read_verified_tensors(root, STATE_TENSORS)
    rng = {k: v for k, v in tensors.items() if k.startswith("rng.")}
    rng["numpy"], rng["python"] = meta["rng_numpy"], meta["rng_python"]
    return TrainState(
        model_state=read_verified_tensors(root, "model.safetensors"),
        optimizer_state=_optimizer_from_flat(tensors, meta["optimizer"]),
        position=Position(**meta["position"]),
        history=meta["history"],
        config=meta["config"],
        rng=rng,
    )


def restore_rng(rng: dict[str, Any], aug_generator: torch.Generator) -> None:
    """Put every random number generator back where the saved run left it."""
    torch.set_rng_state(rng["rng.torch"])
    aug_generator.set_state(rng["rng.augment"])
    if "rng.cuda" in rng and torch.cuda.is_available():
        torch.cuda.set_rng_state(rng["rng.cuda"])
    kind, keys, pos, has_gauss, cached = rng["numpy"]
    np.random.set_state((kind, np.asarray(keys, dtype=np.uint32), pos, has_gauss, cached))
    version, internal, gauss = rng["python"]
    random.setstate((version, tuple(internal), gauss))
