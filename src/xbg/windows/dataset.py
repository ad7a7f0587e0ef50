"""``WindowDataset``: window index -> dict of tensors, streamed from the episode store.

Item (T = steps, H = W = dataset image size)::

    rgb      uint8   (T, 3, H, W)  RGB order; float conversion and augmentation happen on
                                   the training device, batched
    depth    float32 (T, 1, H, W)  depth clamped at ``depth_clamp_mm`` and divided by it
    state    float32 (T, 32)       [currents, joint positions, walking goal], z-scored
    target   float32 (K, 24)       [joint positions, walking goal] ``lookahead - K + 1 ...
                                   lookahead`` steps after the newest input (K = ``chunk_steps``,
                                   ``ModelConfig.chunk_steps``; 1: ``lookahead`` only), z-scored
                                   with the same statistics; in a relabelled episode the
                                   operator's branch label of the newest frame
    frames   int64   (T,)          frame indices of the inputs (for feature caches)
    behaviour int64  (T,)          behaviour id of each input frame (-1 = unknown)
    episode  int64   ()            index into ``episode_ids``
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch
import zarr
from torch.utils.data import Dataset as TorchDataset

from xbg.dataset.image import depth_unit
from xbg.dataset.reader import Dataset, Episode
from xbg.dataset.stats import NormStats, state_array
from xbg.spec.errors import DataError
from xbg.spec.timing import TIMING
from xbg.windows.index import target_frame, window_frames, window_index


@dataclass(frozen=True, kw_only=True)
class WindowConfig:
    """Window geometry, the one source of it: training windows its data with it, the checkpoint
    records it (``checkpoint.json``'s ``window``, these four keys) and the runner streams the
    network with it (see ``xbg.windows.index``).

    Args:
        steps: frames per window (16).
        stride: camera frames between two steps of a window (3: 10 Hz at the 30 Hz camera).
        lookahead_steps: how many strides after the newest frame the target is (10: 1 s).
        depth_clamp_mm: depth beyond this is clamped, then divided by it into [0, 1] (4000).
    """

    steps: int = TIMING.window_steps
    stride: int = TIMING.stride_frames
    lookahead_steps: int = TIMING.lookahead_steps
    depth_clamp_mm: float = TIMING.depth_clamp_mm

    def __post_init__(self) -> None:
        if self.steps < 1 or self.stride < 1 or self.lookahead_steps < 0 or self.depth_clamp_mm <= 0:
            raise ValueError(f"invalid window geometry {self}")


READ_GAP_FRAMES = 64
"""Frames closer than this are read as one slice: decoding the frames between them costs less
than zarr's per-call overhead (~1 ms), and a slice is far faster than zarr's orthogonal
selection of scattered frames (measured, zarr 3.1)."""


def read_frames(array: zarr.Array, frames: np.ndarray) -> np.ndarray:
    """``array[frames]`` for a per-frame array, any order and repeats: (len(frames), ...).

    The frames are read as slices, one per run of frames less than ``READ_GAP_FRAMES`` apart.
    """
    frames = np.asarray(frames, dtype=np.int64)
    if frames.size and (frames.min() < 0 or frames.max() >= array.shape[0]):
        raise IndexError(f"frames {frames.min()}..{frames.max()} outside 0..{array.shape[0] - 1}")
    wanted = np.unique(frames)
    parts = []
    for run in np.split(wanted, np.flatnonzero(np.diff(wanted) >= READ_GAP_FRAMES) + 1):
        if run.size:
            lo, hi = int(run[0]), int(run[-1]) + 1
            with zarr.config.set({"codec_pipeline.batch_size": hi - lo}):
                parts.append(np.asarray(array[lo:hi])[run - lo])
    if not parts:
        return np.zeros((0, *array.shape[1:]), dtype=array.dtype)
    return np.concatenate(parts)[np.searchsorted(wanted, frames)]


def image_bytes(dataset: Dataset, episode_ids: list[str]) -> int:
    """Decoded size of the RGB and depth frames of ``episode_ids`` (what ``in_memory`` holds)."""
    if not episode_ids:
        return 0
    first = dataset.episode(episode_ids[0])
    per_frame = sum(int(np.prod(first[k].shape[1:])) * first[k].dtype.itemsize for k in ("rgb", "depth_mm"))
    return per_frame * sum(dataset.episode(e).n_frames for e in episode_ids)


class WindowDataset(TorchDataset[dict[str, torch.Tensor]]):
    """Windows of the episodes ``episode_ids`` of ``dataset``.

    Images stream from disk (``read_frames``), or with ``in_memory`` are decoded once
    into RAM (``image_bytes`` tells how much): a frame is read by up to 48 windows.
    """

    def __init__(
        self,
        dataset: Dataset,
        episode_ids: list[str],
        stats: NormStats,
        config: WindowConfig | None = None,
        *,
        in_memory: bool = False,
        chunk_steps: int = 1,
    ) -> None:
        self.dataset = dataset
        self.config = config or WindowConfig()
        if not 1 <= chunk_steps <= max(self.config.lookahead_steps, 1):
            raise ValueError(f"chunk_steps must be 1..lookahead_steps ({self.config.lookahead_steps}), got {chunk_steps}")
        # Window steps ahead of each chunk step's target, ascending; the last is ``lookahead_steps``.
        self.chunk_lookaheads = np.arange(self.config.lookahead_steps - chunk_steps + 1, self.config.lookahead_steps + 1)
        self.stats = stats
        stats.check_names(dataset.spec.state_names, source=str(dataset.root))
        self.episodes: list[Episode] = [dataset.episode(e) for e in episode_ids]
        self.episode_ids = list(episode_ids)
        # The small per-frame vectors are loaded once (32 floats a frame); images stay on disk.
        self._state = [stats.state(state_array(ep)) for ep in self.episodes]
        self._behaviour = [ep.load("behaviour_id").astype(np.int64) for ep in self.episodes]
        relabels = [_checked_relabels(ep, self.config) for ep in self.episodes]
        self.index = window_index(
            [ep.load("segment") for ep in self.episodes],
            steps=self.config.steps,
            stride=self.config.stride,
            lookahead=self.config.lookahead_steps,
            labelled=[None if r is None else r[0] for r in relabels],
        )
        self._target = slice(dataset.spec.n_currents, dataset.spec.state_dim)
        # z-scored branch labels (T, lookahead_steps, Y) of relabelled episodes, None for the others.
        self._labels = [None if r is None else stats.state_part(r[1], self._target) for r in relabels]
        self._images: list[tuple[np.ndarray, np.ndarray]] | None = None
        if in_memory:
            self._images = [(ep.load("rgb"), ep.load("depth_mm")) for ep in self.episodes]

    def __len__(self) -> int:
        return len(self.index)

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        e, last = (int(v) for v in self.index[i])
        ep = self.episodes[e]
        frames = window_frames(last, steps=self.config.steps, stride=self.config.stride)
        if self._images is not None:
            rgb, depth = (a[frames] for a in self._images[e])
        else:
            rgb, depth = read_frames(ep["rgb"], frames), read_frames(ep["depth_mm"], frames)
        return {
            "rgb": torch.from_numpy(np.ascontiguousarray(rgb.transpose(0, 3, 1, 2))),
            "depth": torch.from_numpy(depth_unit(depth, self.config.depth_clamp_mm)[:, None]),
            "state": torch.from_numpy(self._state[e][frames]),
            "target": torch.from_numpy(self._targets(np.array([e]), np.array([last]))[0]),
            "frames": torch.from_numpy(frames.astype(np.int64)),
            "behaviour": torch.from_numpy(self._behaviour[e][frames]),
            "episode": torch.tensor(e, dtype=torch.int64),
        }

    def _targets(self, episode: np.ndarray, last: np.ndarray) -> np.ndarray:
        """(B, K, Y) z-scored targets of windows ``(episode, last)`` at ``chunk_lookaheads``: the
        episode's own states then, or in a relabelled episode the operator's branch label."""
        frames = target_frame(last[:, None], stride=self.config.stride, lookahead=self.chunk_lookaheads)
        out = []
        for e, newest, f in zip(episode.tolist(), last.tolist(), frames, strict=True):
            labels = self._labels[e]
            out.append(self._state[e][f, self._target] if labels is None else labels[newest, self.chunk_lookaheads - 1])
        return np.stack(out)

    def distinct_batch(self, indices: Sequence[int]) -> dict[str, torch.Tensor]:
        """The windows ``indices`` as their distinct frames, each (episode, frame) read once.

        Returns the per-frame keys of ``__getitem__`` for the N distinct frames, in (episode,
        frame) order, as one-step windows: ``rgb`` (N, 1, 3, H, W), ``depth`` (N, 1, 1, H, W),
        ``state`` (N, 1, S), ``frames`` and ``behaviour`` (N, 1), ``episode`` (N,); the
        windows' ``target`` (B, K, Y); and ``frame_index`` (B, T), the row of each window step.
        The same tensors as ``xbg.train.batch.distinct_frames`` of the collated windows
        (tested), without building the B x T frames that overlapping windows repeat.
        """
        rows = self.index[np.asarray(indices, dtype=np.int64)]
        episode, last = rows[:, 0], rows[:, 1]
        frames = window_frames(last, steps=self.config.steps, stride=self.config.stride)  # (B, T)
        span = int(frames.max()) + 1
        keys, inverse = np.unique(episode[:, None] * span + frames, return_inverse=True)
        ep_of, frame_of = keys // span, keys % span
        rgb, depth, state, behaviour = [], [], [], []
        for e in np.unique(ep_of):  # keys are sorted, so each episode's frames are one run
            fs = frame_of[ep_of == e]
            if self._images is not None:
                rgb.append(self._images[e][0][fs])
                depth.append(self._images[e][1][fs])
            else:
                rgb.append(read_frames(self.episodes[e]["rgb"], fs))
                depth.append(read_frames(self.episodes[e]["depth_mm"], fs))
            state.append(self._state[e][fs])
            behaviour.append(self._behaviour[e][fs])
        return {
            "rgb": torch.from_numpy(np.ascontiguousarray(np.concatenate(rgb).transpose(0, 3, 1, 2)))[:, None],
            "depth": torch.from_numpy(depth_unit(np.concatenate(depth), self.config.depth_clamp_mm))[:, None, None],
            "state": torch.from_numpy(np.concatenate(state))[:, None],
            "frames": torch.from_numpy(frame_of.astype(np.int64))[:, None],
            "behaviour": torch.from_numpy(np.concatenate(behaviour))[:, None],
            "episode": torch.from_numpy(ep_of.astype(np.int64)),
            "target": torch.from_numpy(self._targets(episode, last)),
            "frame_index": torch.from_numpy(inverse.reshape(frames.shape).astype(np.int64)),
        }


class DistinctBatches(TorchDataset[dict[str, torch.Tensor]]):
    """``order`` dealt in batches of ``batch_size`` windows, item b = ``windows.distinct_batch``
    of batch b (the last may be short). Load with ``DataLoader(..., batch_size=None)``."""

    def __init__(self, windows: WindowDataset, order: Sequence[int], batch_size: int) -> None:
        self.windows, self.order, self.batch_size = windows, list(order), batch_size

    def __len__(self) -> int:
        return -(-len(self.order) // self.batch_size)

    def __getitem__(self, b: int) -> dict[str, torch.Tensor]:
        if not 0 <= b < len(self):
            raise IndexError(b)
        return self.windows.distinct_batch(self.order[b * self.batch_size : (b + 1) * self.batch_size])


def _checked_relabels(episode: Episode, config: WindowConfig) -> tuple[np.ndarray, np.ndarray] | None:
    """``episode.relabels()``, refused unless its labels span this window geometry: label
    row j is ``j + 1`` strides of ``meta["relabel"]["stride"]`` frames ahead."""
    relabels = episode.relabels()
    if relabels is None:
        return None
    stride = (episode.meta.get("relabel") or {}).get("stride")
    steps = relabels[1].shape[1]
    if stride != config.stride or steps < config.lookahead_steps:
        raise DataError(f"branch labels of {steps} steps every {stride} frames; windows need "
                        f"{config.lookahead_steps} steps every {config.stride} frames", source=str(episode.path))  # fmt: skip
    return relabels


def failed_demonstrations(dataset: Dataset) -> list[str]:
    """Ids of episodes whose metadata records a failed demonstration, sorted.

    The simulator writes ``meta["expert"]["success"]`` (its predicates scored the scripted
    operator); episodes without that record (robot logs) are never listed, nor are relabelled
    episodes (``meta["relabel"]``), where a policy drove and the operator's labels are what
    they are for.
    """
    return sorted(ep.episode_id for ep in dataset.episodes
                  if ep.meta.get("expert", {}).get("success") is False and "relabel" not in ep.meta)  # fmt: skip


def split_episodes(dataset: Dataset, *, val_fraction: float, seed: int,
                   exclude: Sequence[str] = ()) -> tuple[list[str], list[str]]:  # fmt: skip
    """Deterministic train/validation split **by episode** (never by window).

    Stratified by behaviour label where labels exist, so each behaviour with >= 2 episodes
    keeps at least one in training and, when ``val_fraction > 0``, one in validation.
    Episodes in ``exclude`` are in neither list. Relabelled episodes (``meta["relabel"]``)
    always train: validation stays the demonstrations alone, the same split whatever rounds
    of relabelling joined the dataset.
    """
    if not 0.0 <= val_fraction < 1.0:
        raise ValueError(f"val_fraction must be in [0, 1), got {val_fraction}")
    by_label: dict[str, list[str]] = {}
    relabelled = []
    for ep in dataset.episodes:
        if ep.episode_id in exclude:
            continue
        if "relabel" in ep.meta:
            relabelled.append(ep.episode_id)
        else:
            by_label.setdefault(str(ep.meta.get("behaviour", "unknown")), []).append(ep.episode_id)
    if not by_label and not relabelled:
        raise DataError("dataset has no episodes" + (f" left after excluding {len(exclude)}" if exclude else ""),
                        source=str(dataset.root))  # fmt: skip
    rng = np.random.default_rng(seed)
    train, val = [], []
    for label in sorted(by_label):
        ids = sorted(by_label[label])
        rng.shuffle(ids)
        n_val = int(round(val_fraction * len(ids)))
        if val_fraction > 0 and len(ids) >= 2:
            n_val = min(max(n_val, 1), len(ids) - 1)
        else:
            n_val = 0 if len(ids) < 2 else n_val
        val += ids[:n_val]
        train += ids[n_val:]
    return sorted(train + relabelled), sorted(val)
