"""Turn a ``WindowDataset`` batch into model inputs on the training device."""

from __future__ import annotations

from collections.abc import Callable
from contextlib import nullcontext
from dataclasses import dataclass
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
    (``rgb``, ``depth``, ``state``, ``frames``) as N one-step windows (N, 1, ...) with their
    ``episode`` (N,) and the untouched ``target`` (B, Y) (and ``chunk_target`` (B, K, Y) if
    present); ``frame_index`` (B, T) maps each
    window step to its row in 0..N-1.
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
    for key in ("target", "chunk_target"):
        if key in batch:
            out[key] = batch[key]
    return out, inverse.reshape(b, t)


def window_states(batch: dict[str, torch.Tensor]) -> torch.Tensor:
    """(B, T, S) states of a batch's windows, from either layout (windows or distinct frames)."""
    if "frame_index" in batch:
        return batch["state"][:, 0][batch["frame_index"]]
    return batch["state"]


@dataclass(frozen=True)
class BatchPrediction:
    """``pred`` and ``target`` (B, Y) float32, or (B, K, Y) for a chunk's ``raw`` prediction
    (``pred`` (B, 2, ...) with ``branches``); ``behaviour_loss`` (scalar) when asked for."""

    pred: torch.Tensor
    target: torch.Tensor
    behaviour_loss: torch.Tensor | None = None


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
    state_dropout: float = 0.0,
    state_noise: float = 0.0,
    behaviour: bool = False,
    raw: bool = False,
    branches: bool = False,
) -> BatchPrediction:
    """One forward pass shared by training and validation.

    ``batch`` holds collated windows, or a window batch already reduced to its distinct
    frames (``WindowDataset.distinct_batch``, with ``frame_index``).
    ``call`` is what runs the network (the DDP/compiled wrapper in training; ``model``
    itself by default). Without ``augment`` every distinct (episode, frame) of the batch is
    encoded once (``distinct_frames``); with it (training only; its draws are per window)
    each window's frames are augmented and encoded separately. With a ``cache`` the frozen
    backbone's features of each (episode, frame) come from it instead of the images.
    ``state_dropout`` (training only) replaces a frame's whole proprioceptive vector by the
    training mean (0 after z-scoring) with that probability, drawn from ``generator``;
    ``state_noise`` (training only) adds N(0, state_noise^2) to every z-scored state value
    (one draw per distinct frame, so windows that share a frame see the same noise).
    ``behaviour`` also returns the cross-entropy of the model's per-frame behaviour head
    against the frames' ``behaviour`` ids (unknown ids, -1, are left out).
    ``raw`` returns all the head's values (training; ``XBGNet.temporal``): (B, Y + 1) for a
    model with ``walk_decision``; (B, K, Y) for a chunk, then against the batch's
    ``chunk_target``. ``branches`` (a model with ``walk_branch``) returns both heads' values
    stacked on dim 1 (``XBGNet.temporal``), against the same target.
    """
    frame_index = batch.get("frame_index")
    if frame_index is not None:  # already distinct frames (``WindowDataset.distinct_batch``)
        if augment is not None:
            raise ValueError("a distinct-frame batch cannot be augmented per window; load windows instead")
        batch = {k: v for k, v in batch.items() if k != "frame_index"}
    elif augment is None:
        batch, frame_index = distinct_frames(batch)
    inputs = to_model_inputs(batch, device=device, image_size=image_size)
    rgb = inputs["rgb"] if model.config.uses_rgb else None
    if augment is not None and rgb is not None:
        rgb = augment(rgb, generator=generator)
    features = None
    depth, state = inputs["depth"], inputs["state"]
    if state_dropout > 0:
        keep = torch.rand(state.shape[:-1], generator=generator) >= state_dropout
        state = state * keep.unsqueeze(-1).to(state.device, state.dtype)
    if state_noise > 0:
        noise = torch.randn(state.shape, generator=generator) * state_noise
        state = state + noise.to(state.device, state.dtype)
    labels = inputs["behaviour"].flatten() if behaviour else None
    amp: Any = torch.autocast(device.type, dtype=amp_dtype) if amp_dtype is not None else nullcontext()
    with amp:
        if cache is not None and rgb is not None:
            ids = [episode_ids[int(e)] for e in batch["episode"]]
            features = cache.features(rgb, episode_ids=ids, frames=batch["frames"], compute=model.rgb_features)
            rgb = None
        if frame_index is not None:  # (N, 1, ...) one-step windows -> (N, ...) frames
            rgb, depth, state, features = (None if x is None else x[:, 0] for x in (rgb, depth, state, features))
            frame_index = frame_index.to(device)
        out = (call or model)(rgb, depth, state, rgb_features=features, frame_index=frame_index,
                              with_behaviour=behaviour, raw=raw, branches=branches)
    target = inputs["chunk_target"] if raw and "chunk_target" in inputs else inputs["target"]
    if labels is None:
        return BatchPrediction(pred=out.float(), target=target)
    pred, logits = out
    known = labels >= 0
    loss = F.cross_entropy(logits.float()[known], labels[known]) if bool(known.any()) else logits.sum() * 0.0
    return BatchPrediction(pred=pred.float(), target=target, behaviour_loss=loss)
