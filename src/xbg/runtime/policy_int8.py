"""A policy's depth CNNs calibrated for int8 on recorded frames (``xbg policy --depth-int8``).

Calibration reads depth frames spread evenly over a dataset's episodes, preprocessed as the
runner preprocesses a camera frame (resize and crop to the network's size, the checkpoint's
clamp). Half of them (every other one) set the activation ranges; the other half, frames the
ranges never saw, measure how far the int8 maps fall from the fp32 ones.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import torch

from xbg.dataset.image import depth_unit, resize_crop_depth
from xbg.dataset.reader import Dataset
from xbg.model.int8 import Ranges, calibrate_depth_ranges, int8_depth_cnn, int8_error
from xbg.runtime.policy_spec import PolicySpec
from xbg.runtime.runner import PolicyRunner
from xbg.spec.errors import DataError

BATCH = 32  # frames per calibration forward


def depth_frames(dataset: Path, *, count: int, image_size: int, clamp_mm: float) -> torch.Tensor:
    """(count, 1, S, S) float32 depth in [0, 1]: frames evenly spaced over all of ``dataset``'s
    frames, as the runner feeds the depth CNN."""
    episodes = Dataset(Path(dataset)).episodes
    lengths = [ep.n_frames for ep in episodes]
    total = sum(lengths)
    if total < count:
        raise DataError(f"{dataset}: {total} frames, calibrating the int8 depth CNN asks {count}")
    picks = np.linspace(0, total - 1, count).round().astype(np.int64)
    starts = np.cumsum([0, *lengths])
    out = []
    for i, ep in enumerate(episodes):
        mine = picks[(picks >= starts[i]) & (picks < starts[i + 1])] - starts[i]
        if len(mine):
            depth_mm = ep.load("depth_mm")[mine]
            out += [depth_unit(resize_crop_depth(d, image_size), clamp_mm) for d in depth_mm]
    return torch.from_numpy(np.stack(out)[:, None].astype(np.float32))


def _calibrate(runner: PolicyRunner, depth: torch.Tensor, name: Path) -> tuple[Ranges, dict[str, float]]:
    """The ranges of ``runner``'s depth CNN from the even frames of ``depth`` and its int8 error
    on the odd ones."""
    depth_cnn = runner.model.depth_cnn
    if depth_cnn is None:
        raise DataError(f"{name}: an RGB-only network has no depth CNN to run in int8")
    calibration, held_out = depth[0::2], depth[1::2]
    ranges = calibrate_depth_ranges(depth_cnn, calibration.split(BATCH))
    int8 = int8_depth_cnn(depth_cnn, ranges, image_size=runner.image_size)
    return ranges, int8_error(depth_cnn, int8, held_out.split(BATCH))


def with_depth_int8(spec: PolicySpec, dataset: Path, *, frames: int = 256) -> tuple[PolicySpec, dict[str, Any]]:
    """``spec`` with its depth CNNs in int8, calibrated on ``frames`` frames of ``dataset`` and
    measured on as many others; the error per network (``int8_error``'s ``max_rel``, ``rms_rel``).
    The networks are read as the runtime reads them; the frames once per image size and clamp."""
    if frames < 1:
        raise ValueError(f"frames must be at least 1, got {frames}")
    read: dict[tuple[int, float], torch.Tensor] = {}

    def calibrated(checkpoint: Path) -> tuple[Ranges, dict[str, float]]:
        runner = PolicyRunner.from_checkpoint(checkpoint)
        key = (runner.image_size, runner.window.depth_clamp_mm)
        if key not in read:
            read[key] = depth_frames(dataset, count=2 * frames, image_size=key[0], clamp_mm=key[1])
        return _calibrate(runner, read[key], checkpoint)

    joints, joints_error = calibrated(spec.checkpoint)
    errors: dict[str, Any] = {"checkpoint": joints_error, "walking_checkpoint": None}
    walking = None
    if spec.walking_checkpoint is not None:
        walking, errors["walking_checkpoint"] = calibrated(spec.walking_checkpoint)
    return dataclasses.replace(spec, depth_int8=(joints, walking)), errors
