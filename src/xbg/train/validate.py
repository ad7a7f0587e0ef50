"""Validation: MSE on z-scored targets, overall and per output group."""

from __future__ import annotations

import torch
from torch.utils.data import DataLoader

from xbg.model.xbg_net import XBGNet
from xbg.train.batch import predict_batch
from xbg.train.feature_cache import FeatureCache
from xbg.train.groups import output_groups
from xbg.windows.dataset import DistinctBatches, WindowDataset


def validate(
    model: XBGNet,
    dataset: WindowDataset,
    *,
    device: torch.device,
    batch_size: int,
    amp_dtype: torch.dtype | None,
    cache: FeatureCache | None,
) -> dict[str, float]:
    """``val_loss`` (mean over windows and outputs) and ``val_<group>`` for each output group:
    the MSE of the prediction ``lookahead`` ahead (a chunk's last horizon), z-scored."""
    spec = dataset.dataset.spec
    was_training = model.training
    model.eval()
    sq_sum = torch.zeros(spec.target_dim, dtype=torch.float64)
    n = 0
    loader = DataLoader(DistinctBatches(dataset, range(len(dataset)), batch_size), batch_size=None)
    with torch.no_grad():
        for batch in loader:
            out = predict_batch(model, batch, device=device, amp_dtype=amp_dtype, cache=cache, episode_ids=dataset.episode_ids)
            pred, target = out.pred[:, -1], out.target[:, -1]
            sq_sum += ((pred - target) ** 2).sum(0).double().cpu()
            n += len(pred)
    model.train(was_training)
    per_output = sq_sum / max(n, 1)
    out = {"val_loss": float(per_output.mean())}
    for name, idx in output_groups(spec).items():
        out[f"val_{name}"] = float(per_output[idx].mean())
    return out
