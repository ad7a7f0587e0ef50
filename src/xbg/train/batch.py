"""Turn a ``WindowDataset`` batch into model inputs on the training device."""

from __future__ import annotations

from collections.abc import Callable
from contextlib import nullcontext
from typing import Any

import torch
import torch.nn.functional as F

from xbg.model.xbg_net import XBGNet
from xbg.train.feature_cache import FeatureCache


def to_model_inputs(
    batch: dict[str, torch.Tensor], *, device: torch.device, image_size: int
) -> dict[str, torch.Tensor]:
    """Move a batch to ``device``; RGB uint8 -> float [0, 1]; resize images if needed.

    Args:
        batch: ``rgb`` u8 (B, T, 3, H, W), ``depth`` f32 (B, T, 1, H, W) in [0, 1],
            ``state`` f32 (B, T, S), ``target`` f32 (B, Y), ``frames`` i64 (B, T), ``episode`` i64 (B,).
        image_size: the model's input size; a dataset stored at another size is resized here
            (bilinear, antialiased, on the device) so the stored images stay untouched.

    Returns:
        The same keys, float images at ``image_size``.
    """
    out = {k: v.to(device, non_blocking=True) for k, v in batch.items()}
    out["rgb"] = out["rgb"].float().div_(255.0)
    for key in ("rgb", "depth"):
        x = out[key]
        if x.shape[-1] != image_size or x.shape[-2] != image_size:
            b, t = x.shape[:2]
            x = F.interpolate(x.flatten(0, 1), size=(image_size, image_size), mode="bilinear",
                              antialias=True, align_corners=False)
            out[key] = x.reshape(b, t, *x.shape[1:])
    return out


def predict_batch(
    model: XBGNet,
    batch: dict[str, torch.Tensor],
    *,
    device: torch.device,
    image_size: int,
    amp_dtype: torch.dtype | None,
    cache: FeatureCache | None,
    episode_ids: list[str],
    call: Callable[..., torch.Tensor] | None = None,
    augment: Callable[..., torch.Tensor] | None = None,
    generator: torch.Generator | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """One forward pass shared by training and validation: ``(pred, target)``, both (B, Y) f32.

    ``call`` is what runs the network (the DDP/compiled wrapper in training; ``model``
    itself by default). With a ``cache`` the frozen backbone's features of each
    (episode, frame) come from it instead of the images; ``augment`` (training only) is
    applied to the RGB frames before.
    """
    inputs = to_model_inputs(batch, device=device, image_size=image_size)
    rgb = inputs["rgb"] if model.config.uses_rgb else None
    if augment is not None and rgb is not None:
        rgb = augment(rgb, generator=generator)
    features = None
    amp: Any = torch.autocast(device.type, dtype=amp_dtype) if amp_dtype is not None else nullcontext()
    with amp:
        if cache is not None and rgb is not None:
            ids = [episode_ids[int(e)] for e in batch["episode"]]
            features = cache.features(rgb, episode_ids=ids, frames=batch["frames"], compute=model.rgb_features)
            rgb = None
        pred = (call or model)(rgb, inputs["depth"], inputs["state"], rgb_features=features)
    return pred.float(), inputs["target"]
