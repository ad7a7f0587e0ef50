"""Validation: MSE on z-scored targets, overall and per output group."""

from __future__ import annotations

from contextlib import nullcontext

import torch
from torch.utils.data import DataLoader

from xbg.model.xbg_net import XBGNet
from xbg.spec.robot import RobotSpec
from xbg.train.batch import to_model_inputs
from xbg.train.feature_cache import FeatureCache
from xbg.train.groups import output_groups
from xbg.windows.dataset import WindowDataset


def validate(
    model: XBGNet,
    dataset: WindowDataset,
    episode_ids: list[str],
    *,
    spec: RobotSpec,
    device: torch.device,
    batch_size: int,
    amp_dtype: torch.dtype | None,
    cache: FeatureCache | None,
    image_size: int,
) -> dict[str, float]:
    """``val_loss`` (mean over windows and outputs) and ``val_<group>`` for each output group."""
    was_training = model.training
    model.eval()
    sq_sum = torch.zeros(spec.target_dim, dtype=torch.float64)
    n = 0
    loader = DataLoader(dataset, batch_size=batch_size, shuffle=False, generator=torch.Generator().manual_seed(0))
    with torch.no_grad():
        for batch in loader:
            inputs = to_model_inputs(batch, device=device, image_size=image_size)
            rgb = inputs["rgb"] if model.config.uses_rgb else None
            features = None
            amp = torch.autocast(device.type, dtype=amp_dtype) if amp_dtype is not None else nullcontext()
            with amp:
                if cache is not None and rgb is not None:
                    ids = [episode_ids[int(e)] for e in batch["episode"]]
                    features = cache.features(rgb, episode_ids=ids, frames=batch["frames"], compute=model.rgb_features)
                    rgb = None
                pred = model(rgb, inputs["depth"], inputs["state"], rgb_features=features)
            sq_sum += ((pred.float() - inputs["target"]) ** 2).sum(0).double().cpu()
            n += len(pred)
    model.train(was_training)
    per_output = sq_sum / max(n, 1)
    out = {"val_loss": float(per_output.mean())}
    for name, idx in output_groups(spec).items():
        out[f"val_{name}"] = float(per_output[idx].mean())
    return out
