"""Weight averaging: one network whose weights are the mean of several checkpoints' weights.

Averaging the last epochs of one constant-rate run (stochastic weight averaging, Izmailov et
al. 2018) lands nearer the middle of the region the optimiser wanders in at the end, where
any single epoch is one noisy point of it (on this project's CPU demo it did not raise the
closed-loop success: docs/experiments.md). Only checkpoints of one run are meant: networks
trained apart share no basin, and their mean is not a network of either.

Floating-point tensors are averaged in float64 and stored in their own dtype; every other
tensor (BatchNorm's ``num_batches_tracked``) must be equal in all of them. The frozen
backbone's BatchNorm statistics are the same in every epoch of a run, and no trainable part
of ``XBGNet`` has BatchNorm, so the mean needs no recalibration.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path

import torch

from xbg.model.checkpoint import INFO_FILE, MODEL_FILE, read_verified_tensors, tensors_to_bytes
from xbg.model.manifest import verify_manifest, write_dir_atomic
from xbg.spec.errors import CheckpointError


def average_state(
    states: Sequence[Mapping[str, torch.Tensor]], *, names: Sequence[str] | None = None
) -> dict[str, torch.Tensor]:
    """The element-wise mean of state dicts with the same keys and shapes.

    ``names`` label the states in errors (default: their positions).
    """
    if not states:
        raise ValueError("nothing to average")
    labels = list(names) if names is not None else [f"state {i}" for i in range(len(states))]
    first = states[0]
    out: dict[str, torch.Tensor] = {}
    for label, state in zip(labels[1:], states[1:], strict=True):
        if set(state) != set(first):
            diff = sorted(set(state) ^ set(first))
            raise CheckpointError(f"{label}: tensors differ from {labels[0]}'s: {diff[:5]}")
    for key, ref in first.items():
        values = [s[key] for s in states]
        for label, v in zip(labels, values, strict=True):
            if v.shape != ref.shape or v.dtype != ref.dtype:
                raise CheckpointError(f"{label}: {key!r} is {v.dtype}{tuple(v.shape)}, "
                                      f"{labels[0]} has {ref.dtype}{tuple(ref.shape)}")
        if ref.is_floating_point():
            out[key] = (torch.stack([v.double() for v in values]).mean(0)).to(ref.dtype)
        else:
            for label, v in zip(labels, values, strict=True):
                if not torch.equal(v, ref):
                    raise CheckpointError(f"{label}: non-float tensor {key!r} differs from "
                                          f"{labels[0]}'s; cannot average")
            out[key] = ref.clone()
    return out


def mean_weights(
    roots: Sequence[Path], *, required: tuple[str, ...] = (MODEL_FILE,)
) -> dict[str, torch.Tensor]:
    """The mean of the weights of checkpoint directories ``roots``, each manifest verified
    once (every listed file, and ``required`` must be listed)."""
    states = []
    for root in roots:
        verify_manifest(Path(root), required=required)
        states.append(read_verified_tensors(Path(root), MODEL_FILE))
    return average_state(states, names=[str(r) for r in roots])


def average_checkpoints(paths: Sequence[Path], out: Path) -> Path:
    """Write checkpoint ``out``: the mean of ``paths``' weights, with the newest one's metadata
    and the averaged checkpoints' names under ``summary["averaged"]``. The model configs,
    normaliser statistics and feature names must agree."""
    if not paths:
        raise ValueError("no checkpoint to average")
    roots = [Path(p) for p in paths]
    mean = mean_weights(roots, required=(MODEL_FILE, INFO_FILE))  # verifies checkpoint.json too
    infos = [json.loads((root / INFO_FILE).read_text()) for root in roots]
    for root, info in zip(roots[1:], infos[1:], strict=True):
        for key in ("model", "stats", "input_names", "output_names", "robot"):
            if info.get(key) != infos[0].get(key):
                raise CheckpointError(f"{root / INFO_FILE}: {key!r} differs from {roots[0]}'s; "
                                      "not checkpoints of one run")
    info = dict(infos[-1])
    info["summary"] = {**info.get("summary", {}), "averaged": [r.name for r in roots]}
    return write_dir_atomic(Path(out), {MODEL_FILE: tensors_to_bytes(mean),
                                        INFO_FILE: (json.dumps(info, indent=2) + "\n").encode()})


__all__ = ["average_checkpoints", "average_state", "mean_weights"]
