"""Turn a ``WindowDataset`` batch into model inputs on the training device."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from contextlib import nullcontext
from dataclasses import dataclass
from typing import Any

import torch
import torch.nn.functional as F

from xbg.model.xbg_net import NetOutputs, XBGNet
from xbg.train.feature_cache import FeatureCache


def to_model_inputs(
    batch: dict[str, torch.Tensor], *, device: torch.device, image_size: int
) -> dict[str, torch.Tensor]:
    """Move a batch to ``device``; RGB uint8 -> float [0, 1]; resize images if needed.

    Args:
        batch: ``rgb`` u8 (B, T, 3, H, W), ``depth`` f32 (B, T, 1, H, W) in [0, 1],
            ``state`` f32 (B, T, S), ``target`` f32 (B, K, Y), ``frames`` i64 (B, T), ``episode`` i64 (B,).
        image_size: the model's input size; a dataset stored at another size is resized here
            (bilinear, antialiased, on the device) so the stored images stay untouched.

    Returns:
        The same keys, float images at ``image_size``.
    """
    out = {k: v.to(device, non_blocking=True) for k, v in batch.items()}
    out["rgb"] = out["rgb"].float().div_(255.0)
    for key in ("rgb", "depth"):
        b, t = out[key].shape[:2]
        x = resize_frames(out[key].flatten(0, 1), image_size)
        out[key] = x.reshape(b, t, *x.shape[1:])
    return out


def resize_frames(x: torch.Tensor, image_size: int) -> torch.Tensor:
    """(N, C, H, W) float -> (N, C, image_size, image_size), bilinear antialiased (or as is)."""
    if x.shape[-1] == image_size and x.shape[-2] == image_size:
        return x
    return F.interpolate(x, size=(image_size, image_size), mode="bilinear", antialias=True, align_corners=False)


def distinct_frames(batch: dict[str, torch.Tensor]) -> tuple[dict[str, torch.Tensor], torch.Tensor]:
    """Each (episode, frame) of a batch once: overlapping windows share most of their frames.

    Returns ``(frames_batch, frame_index)``: ``frames_batch`` has the per-frame keys
    (``rgb``, ``depth``, ``state``, ``frames``, ``behaviour``) as N one-step windows (N, 1, ...)
    with their ``episode`` (N,) and the untouched ``target`` (B, K, Y); ``frame_index`` (B, T)
    maps each window step to its row in 0..N-1.
    """
    b, t = batch["frames"].shape
    episode = batch["episode"].repeat_interleave(t)
    keys = episode * (int(batch["frames"].max()) + 1) + batch["frames"].flatten()
    distinct, inverse = torch.unique(keys, return_inverse=True)
    first = torch.full((len(distinct),), b * t, dtype=torch.int64)
    first.scatter_reduce_(0, inverse, torch.arange(b * t), reduce="amin")
    fields = [k for k in ("rgb", "depth", "state", "frames", "behaviour") if k in batch]
    out = {k: batch[k].flatten(0, 1)[first][:, None] for k in fields}
    out["episode"] = episode[first]
    out["target"] = batch["target"]
    return out, inverse.reshape(b, t)


def window_states(batch: dict[str, torch.Tensor]) -> torch.Tensor:
    """(B, T, S) states of a batch's windows, from either layout (windows or distinct frames)."""
    if "frame_index" in batch:
        return batch["state"][:, 0][batch["frame_index"]]
    return batch["state"]


@dataclass(frozen=True)
class BatchPrediction:
    """One forward pass of a batch, float32.

    Attributes:
        pred: (B, K, Y) z-scored chunk predictions (``NetOutputs.chunk``).
        target: (B, K, Y) z-scored targets of the same horizons; (B, 1, Y), the ``lookahead``
            one, for windows loaded without a chunk (validation compares ``pred[:, -1]``).
        logits: (N, C) behaviour logits of the N encoded frames, or None without a head.
        labels: (N,) the behaviour ids of those frames (-1: unknown).
    """

    pred: torch.Tensor
    target: torch.Tensor
    logits: torch.Tensor | None
    labels: torch.Tensor


def predict_batch(
    model: XBGNet,
    batch: dict[str, torch.Tensor],
    *,
    device: torch.device,
    amp_dtype: torch.dtype | None = None,
    cache: FeatureCache | None = None,
    episode_ids: Sequence[str] = (),
    call: Callable[..., NetOutputs] | None = None,
    augment: Callable[..., torch.Tensor] | None = None,
    state_noise: float = 0.0,
    generator: torch.Generator | None = None,
) -> BatchPrediction:
    """One forward pass shared by training and validation.

    Args:
        batch: collated windows, or windows already reduced to their distinct frames
            (``WindowDataset.distinct_batch``, with ``frame_index``).
        amp_dtype: autocast dtype (bf16), or None for fp32.
        cache: frozen-backbone features of each (episode, frame) (``episode_ids`` names the
            batch's episode indices), used instead of the images.
        call: what runs the network (the DDP / compiled wrapper in training; ``model`` itself
            by default).
        augment: training's RGB augmentation, drawn per window from ``generator``: the
            windows' frames are then encoded window by window. Without it every distinct
            (episode, frame) of the batch is encoded once (``distinct_frames``).
        state_noise: training's N(0, state_noise^2) added to every z-scored state value, drawn
            from ``generator``, one draw per encoded frame (windows that share a frame see the
            same noise).
    """
    frame_index = batch.get("frame_index")
    if frame_index is not None:  # already distinct frames (``WindowDataset.distinct_batch``)
        if augment is not None:
            raise ValueError("a distinct-frame batch cannot be augmented per window; load windows instead")
        batch = {k: v for k, v in batch.items() if k != "frame_index"}
    elif augment is None:
        batch, frame_index = distinct_frames(batch)
    inputs = to_model_inputs(batch, device=device, image_size=model.config.image_size)
    rgb = inputs["rgb"] if model.config.uses_rgb else None
    if augment is not None and rgb is not None:
        rgb = augment(rgb, generator=generator)
    features = None
    depth, state = inputs["depth"], inputs["state"]
    if state_noise > 0:
        noise = torch.randn(state.shape, generator=generator) * state_noise
        state = state + noise.to(state.device, state.dtype)
    amp: Any = torch.autocast(device.type, dtype=amp_dtype) if amp_dtype is not None else nullcontext()
    with amp:
        if cache is not None and rgb is not None:
            ids = [episode_ids[int(e)] for e in batch["episode"]]
            features = cache.features(rgb, episode_ids=ids, frames=batch["frames"], compute=model.rgb_features)
            rgb = None
        if frame_index is not None:  # (N, 1, ...) one-step windows -> (N, ...) frames
            rgb, depth, state, features = (None if x is None else x[:, 0] for x in (rgb, depth, state, features))
            frame_index = frame_index.to(device)
        out = (call or model)(rgb, depth, state, rgb_features=features, frame_index=frame_index)
    logits = None if out.behaviour is None else out.behaviour.float()
    return BatchPrediction(pred=out.chunk.float(), target=inputs["target"], logits=logits,
                           labels=inputs["behaviour"].flatten())
