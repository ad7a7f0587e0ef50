"""Turn a ``WindowDataset`` batch into model inputs on the training device."""

from __future__ import annotations

import torch
import torch.nn.functional as F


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
