"""The training loop. ``train`` reads top to bottom: set up the run (processes, data, model,
optimiser, the loss, or all of them resumed), then for each epoch, for each batch: forward,
loss, backward, step; then validate and write the epoch's checkpoint. One function for every
variant (rgbd / rgb / depth) and preset.

Single process: ``xbg train --config configs/paper.yaml``. Several GPUs (DDP, one process per
GPU, ``DistributedSampler`` with ``set_epoch``):
``torchrun --standalone --nproc_per_node=2 -m xbg.cli.main train --config configs/paper.yaml``.
The batch size is per process; rank 0 validates and writes every file (its ``train_loss`` is
the mean over its own shard). Checked on CPU with the gloo backend and 2 processes.
"""

from __future__ import annotations

import dataclasses
import math
import shutil
import os
import random
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.distributed as dist
from torch.utils.data import DataLoader, DistributedSampler

from xbg.dataset.atomic import write_bytes_atomic, write_json_atomic
from xbg.dataset.reader import Dataset
from xbg.dataset.stats import compute_stats
from xbg.model.checkpoint import save_checkpoint
from xbg.model.precision import native_bf16
from xbg.model.xbg_net import XBGNet
from xbg.spec.depth import episode_depth_model
from xbg.spec.errors import DataError, XbgError
from xbg.train.augment import RgbAugment
from xbg.train.batch import predict_batch, resize_frames, window_states
from xbg.train.config import TrainConfig, config_from_dict
from xbg.train.feature_cache import FeatureCache, cache_key
from xbg.train.loss import TrainingLoss
from xbg.train.metrics import MetricsLog
from xbg.train.state import Position, TrainState, load_train_state, restore_rng, save_train_state
from xbg.train.validate import validate
from xbg.windows.dataset import DistinctBatches, WindowDataset, failed_demonstrations, image_bytes, split_episodes
from xbg.windows.index import grouped_order

# Settings that may change between a run and its resumption without changing the result.
# ``out`` too: a run directory moved or copied elsewhere resumes there.
RESUMABLE_CHANGES = ("out", "epochs", "max_steps", "progress", "tensorboard", "num_workers", "feature_cache_dir",
                     "in_memory_gb")


class TrainingError(XbgError):
    """Training cannot continue (non-finite loss, incompatible resume, empty data)."""


def pick_device(name: str, local_rank: int) -> torch.device:
    if name == "auto":
        name = "cuda" if torch.cuda.is_available() else "cpu"
    if name == "cuda":
        return torch.device("cuda", local_rank)
    return torch.device(name)


def autocast_dtype(precision: str, device: torch.device) -> torch.dtype | None:
    """bf16 when asked for, or when "auto" and the device has fast bf16 (AMX / AVX512-BF16 / GPU)."""
    if precision == "fp32":
        return None
    if precision == "bf16":
        return torch.bfloat16
    if device.type == "cuda":
        return torch.bfloat16 if torch.cuda.is_bf16_supported() else None
    return torch.bfloat16 if native_bf16() else None


def epoch_order(
    train_set: WindowDataset, config: TrainConfig, *, epoch: int, rank: int, world: int
) -> list[int]:
    """This process's window order for ``epoch``: a function of (seed, epoch) only, so a
    resumed run replays it. Grouped runs are dealt to processes in equal contiguous shares."""
    if config.group_windows == 1:
        sampler = DistributedSampler(train_set, num_replicas=world, rank=rank, shuffle=True, seed=config.seed)
        sampler.set_epoch(epoch)
        return list(sampler)
    order = grouped_order(train_set.index, group=config.group_windows, stride=config.window.stride,
                          rng=np.random.default_rng([config.seed, epoch]))
    share = len(order) // world
    return order[rank * share : (rank + 1) * share].tolist()


def resumable_state(run_dir: Path, config: TrainConfig) -> TrainState | None:
    """``RUN/last`` when it exists and was trained with ``config`` (up to ``RESUMABLE_CHANGES``)."""
    if not (run_dir / "last").exists():
        return None
    state = load_train_state(run_dir / "last")
    # Read back as a config: a setting added after the run was saved takes its default (what
    # ran), a retired one at the value that ran is dropped, one that asked for more is refused.
    try:
        saved_config = config_from_dict(state.config)
    except (ValueError, TypeError) as exc:
        raise TrainingError(f"{run_dir / 'last'}: cannot resume ({exc})") from None
    saved = {k: v for k, v in saved_config.to_json().items() if k not in RESUMABLE_CHANGES}
    wanted = {k: v for k, v in config.to_json().items() if k not in RESUMABLE_CHANGES}
    if saved != wanted:
        diff = sorted(k for k in wanted if saved.get(k) != wanted[k])
        raise TrainingError(f"{run_dir / 'last'}: cannot resume with a different config (changed: {diff})")
    return state


def calibration_images(
    train_set: WindowDataset, device: torch.device, image_size: int, *, n_images: int = 512, batch: int = 64
) -> Iterator[torch.Tensor]:
    """(batch, 3, S, S) RGB in [0, 1]: the newest frames of ``n_images`` evenly spaced
    training windows, for ``YoloBackbone.calibrate_batchnorm`` (deterministic)."""
    picks = np.linspace(0, len(train_set) - 1, min(n_images, len(train_set))).round().astype(int)
    for start in range(0, len(picks), batch):
        rgb = torch.stack([train_set[int(i)]["rgb"][-1] for i in picks[start : start + batch]])
        yield resize_frames(rgb.to(device).float().div_(255.0), image_size)


@dataclass(frozen=True, kw_only=True)
class TrainData:
    """The episodes split by episode, their statistics (training episodes only) and windows."""

    dataset: Dataset
    train_set: WindowDataset
    val_set: WindowDataset | None
    skipped: list[str]
    in_memory: bool


def depth_models(dataset: Dataset, episode_ids: list[str]) -> list[str]:
    """The depth models (``xbg.sim.depth_model``) of the simulated episodes among
    ``episode_ids``, sorted; the simulator's depth was exact before episodes recorded it.
    Real-robot episodes add none: their depth is the sensor's."""
    wanted = set(episode_ids)
    found = {episode_depth_model(ep.meta) for ep in dataset.episodes if ep.episode_id in wanted}
    return sorted(model for model in found if model is not None)


def load_data(config: TrainConfig, *, rank: int) -> TrainData:
    dataset = Dataset(Path(config.dataset))
    spec = dataset.spec
    skipped = failed_demonstrations(dataset) if config.skip_failed_demos else []
    if skipped and rank == 0:
        print(f"[train] left out {len(skipped)} failed demonstration(s): {', '.join(skipped)}", flush=True)
    train_ids, val_ids = split_episodes(dataset, val_fraction=config.val_fraction, seed=config.split_seed, exclude=skipped)
    stats = compute_stats([dataset.episode(e) for e in train_ids], spec)
    in_memory = image_bytes(dataset, train_ids + val_ids) <= config.in_memory_gb * 1e9
    train_set = WindowDataset(dataset, train_ids, stats, config.window, in_memory=in_memory,
                              chunk_steps=config.model.chunk_steps)
    # Validation scores the ``lookahead`` prediction only: its windows need no chunk targets.
    val_set = WindowDataset(dataset, val_ids, stats, config.window, in_memory=in_memory) if val_ids else None
    if len(train_set) == 0:
        raise DataError("no training windows (episodes shorter than one window + lookahead?)", source=str(dataset.root))
    if config.model.state_dim != spec.state_dim or config.model.target_dim != spec.target_dim:
        raise TrainingError(f"model dims {config.model.state_dim}/{config.model.target_dim} != robot {spec.state_dim}/{spec.target_dim}")
    if rank == 0 and val_set is None and config.val_fraction > 0:
        print(f"[train] no validation episodes: no behaviour has 2 episodes to hold one out ({len(train_ids)} in all; "
              "val_loss is not reported)", flush=True)  # fmt: skip
    if rank == 0 and dataset.image_size != config.model.image_size:
        print(f"[train] the dataset's {dataset.image_size} px images are resized to the network's "
              f"{config.model.image_size} px", flush=True)  # fmt: skip
    return TrainData(dataset=dataset, train_set=train_set, val_set=val_set, skipped=skipped, in_memory=in_memory)


@dataclass(kw_only=True)
class Run:
    """Everything a training run holds between its steps (``setup_run``)."""

    config: TrainConfig
    dir: Path
    rank: int
    world: int
    device: torch.device
    amp_dtype: torch.dtype | None
    data: TrainData
    model: XBGNet
    step_model: torch.nn.Module  # what runs the forward pass: the model, or its DDP / compiled wrapper
    optimizer: torch.optim.Optimizer
    augment: RgbAugment | None
    aug_generator: torch.Generator  # augmentation and state noise draws
    cache: FeatureCache | None
    cache_key: str
    loss: TrainingLoss
    metrics: MetricsLog
    position: Position
    summary: dict[str, Any]  # the run's resolved settings, in every checkpoint's summary

    def batches(self, epoch: int) -> tuple[Any, int, int]:
        """``(loader, skip, n_steps)`` of ``epoch``: its batches after the ``skip`` a resumed run
        already took, of ``n_steps`` in all."""
        config = self.config
        order = epoch_order(self.data.train_set, config, epoch=epoch, rank=self.rank, world=self.world)
        skip = self.position.step_in_epoch if epoch == self.position.epoch else 0
        remaining = order[skip * config.batch_size :]
        source: Any
        batching: dict[str, Any]
        if self.augment is None:  # each batch read as its distinct frames: ~9x fewer images when grouped
            source, batching = DistinctBatches(self.data.train_set, remaining, config.batch_size), {"batch_size": None}
        else:  # augmentation draws per window, so it needs the windows
            source, batching = self.data.train_set, {"batch_size": config.batch_size, "sampler": remaining}
        loader = DataLoader(source, **batching, num_workers=config.num_workers, pin_memory=self.device.type == "cuda",
                            # Own generator: creating the iterator must not draw from the global
                            # RNG, or a resumed run would drift from an uninterrupted one.
                            generator=torch.Generator().manual_seed(config.seed + epoch))
        return loader, skip, math.ceil(len(order) / config.batch_size)

    def checkpoint_args(self, epoch: int, summary: dict[str, Any]) -> dict[str, Any]:
        """``save_checkpoint``'s keyword arguments; ``window`` is what the runtime streams with."""
        train_set = self.data.train_set
        return {"stats": train_set.stats, "spec": self.data.dataset.spec, "train_episodes": train_set.episode_ids,
                "val_episodes": [] if self.data.val_set is None else self.data.val_set.episode_ids,
                "window": dataclasses.asdict(self.config.window), "epoch": epoch, "summary": summary}

    def save_last(self, position: Position, summary: dict[str, Any]) -> None:
        """The resumable state ``RUN/last`` (rank 0)."""
        if self.rank == 0:
            save_train_state(self.dir / "last", model=self.model, optimizer=self.optimizer,
                             aug_generator=self.aug_generator, position=position, history=self.metrics.history,
                             config=self.config.to_json(), checkpoint=self.checkpoint_args(position.epoch, summary))

    def end_epoch(self, epoch: int, row: dict[str, Any]) -> None:
        """Validate, log ``row`` and write ``RUN/epoch_<epoch>`` and ``RUN/last`` (rank 0)."""
        if self.rank == 0 and self.data.val_set is not None:
            row.update(validate(self.model, self.data.val_set, device=self.device, batch_size=self.config.batch_size,
                                amp_dtype=self.amp_dtype, cache=self.cache))
        if self.rank == 0:
            self.metrics.epoch(row)
            summary = {**self.summary, **row}
            save_checkpoint(self.dir / f"epoch_{epoch}", self.model, **self.checkpoint_args(epoch, summary))
            self.save_last(Position(epoch=epoch + 1, step_in_epoch=0, global_step=row["global_step"]), summary)
            if self.cache is not None and self.cache_key and self.cache.misses and epoch == self.position.epoch:
                self.cache.save(Path(self.config.feature_cache_dir or ""), self.cache_key)  # every frame seen
        if self.world > 1:
            dist.barrier()


def holds_a_run(run_dir: Path) -> bool:
    """Whether ``run_dir`` already holds a training run (its config, an epoch or ``last/``)."""
    return (run_dir / "config.json").exists() or (run_dir / "last").exists() or any(run_dir.glob("epoch_*"))


def setup_run(config: TrainConfig, *, resume: bool, overwrite: bool = False) -> Run:
    """Processes and device, data, model, optimiser, augmentation, feature cache, loss and
    metrics of a run, in the order that fixes every random draw; with ``resume``, the model,
    optimiser, every RNG and the position restored from ``RUN/last``. A directory that holds
    another run is refused unless ``resume`` continues it or ``overwrite`` replaces it (two
    runs mixed in one directory would have one's epochs, the other's config and metrics)."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world > 1 and not dist.is_initialized():
        dist.init_process_group(backend="nccl" if torch.cuda.is_available() else "gloo")
    rank = dist.get_rank() if world > 1 else 0
    device = pick_device(config.device, int(os.environ.get("LOCAL_RANK", "0")))
    if device.type == "cuda":
        torch.cuda.set_device(device)
    amp_dtype = autocast_dtype(config.precision, device)
    run_dir = Path(config.out)
    if rank == 0 and not resume and holds_a_run(run_dir):
        if not overwrite:
            raise TrainingError(f"{run_dir} holds a training run already: --resume continues it, --overwrite "
                                "replaces it, or choose another --out")
        shutil.rmtree(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    state = resumable_state(run_dir, config) if resume else None  # before the data: fail fast
    if resume and state is None and any(run_dir.glob("epoch_*")):
        raise TrainingError(f"{run_dir} holds epochs but no last/ to resume from: starting again would rewrite them. "
                            "--overwrite starts the run again, or choose another --out")  # fmt: skip
    data = load_data(config, rank=rank)

    random.seed(config.seed)
    np.random.seed(config.seed)
    torch.manual_seed(config.seed)
    model = XBGNet(config.model).to(device)
    if config.channels_last:
        model.set_channels_last()
    calibrated = 0
    if model.backbone is not None and config.model.backbone.weights is None:  # (a resume then loads its own)
        calibrated = model.backbone.calibrate_batchnorm(calibration_images(data.train_set, device, config.model.image_size))
    optimizer = torch.optim.Adam([p for p in model.parameters() if p.requires_grad], lr=config.lr)
    augment = RgbAugment(config.augment, image_size=config.model.image_size) if config.augment.enabled else None
    aug_generator = torch.Generator().manual_seed(config.seed + 1)
    position, history = Position(epoch=0, step_in_epoch=0, global_step=0), []
    if state is not None:
        model.load_state_dict(state.model_state)
        optimizer.load_state_dict(state.optimizer_state)
        restore_rng(state.rng, aug_generator)
        position, history = state.position, state.history

    step_model: torch.nn.Module = model
    if world > 1:
        step_model = torch.nn.parallel.DistributedDataParallel(model, device_ids=[device] if device.type == "cuda" else None)
    if config.compile:
        step_model = torch.compile(step_model)  # type: ignore[assignment]
    cache = FeatureCache(dtype=getattr(torch, config.cache_dtype), device=device) if config.uses_feature_cache else None
    key = ""
    if cache is not None and config.feature_cache_dir and model.backbone is not None:
        key = cache_key(model.backbone, image_size=config.model.image_size, dtype=cache.dtype)
        cache.load(Path(config.feature_cache_dir), key)
    lookaheads = tuple(int(s) for s in data.train_set.chunk_lookaheads)
    loss = TrainingLoss.from_config(config, lookaheads=lookaheads, n_currents=data.dataset.spec.n_currents)
    summary: dict[str, Any] = {
        "backbone_init": config.model.backbone.weights or ("random" if config.model.uses_rgb else "n/a"),
        "backbone_bn_calibrated_on_images": calibrated,
        "backbone_trainable": config.model.backbone.trainable,
        "backbone_bn": config.model.backbone.bn,
        "dataset_image_size": data.dataset.image_size,
        "depth_models": depth_models(data.dataset, data.train_set.episode_ids
                                     + ([] if data.val_set is None else data.val_set.episode_ids)),
        "resized_to": config.model.image_size if data.dataset.image_size != config.model.image_size else None,
        "precision": "fp32" if amp_dtype is None else "bf16-autocast",
        "feature_cache": cache is not None,
        "images_in_memory": data.in_memory,
        "world_size": world,
        "failed_demos_left_out": data.skipped,
    }
    if rank == 0:
        import yaml

        write_json_atomic(run_dir / "config.json", {**config.to_json(), "resolved": summary})
        write_bytes_atomic(run_dir / "config.yaml", yaml.safe_dump(config.to_json(), sort_keys=False).encode())
    return Run(config=config, dir=run_dir, rank=rank, world=world, device=device, amp_dtype=amp_dtype, data=data,
               model=model, step_model=step_model, optimizer=optimizer, augment=augment, aug_generator=aug_generator,
               cache=cache, cache_key=key, loss=loss,
               metrics=MetricsLog(run_dir, tensorboard=config.tensorboard and rank == 0, history=history),
               position=position, summary=summary)


def train(config: TrainConfig, *, resume: bool = False, overwrite: bool = False) -> Path:
    """Train ``config.model`` on ``config.dataset``; returns the run directory (``resume`` and
    ``overwrite`` as ``setup_run``)."""
    from tqdm import tqdm

    run = setup_run(config, resume=resume, overwrite=overwrite)
    global_step = run.position.global_step
    for epoch in range(run.position.epoch, config.epochs):
        loader, step_in_epoch, n_steps = run.batches(epoch)
        bar = tqdm(loader, total=n_steps, initial=step_in_epoch, desc=f"epoch {epoch}", unit="batch",
                   disable=not config.progress or run.rank != 0, dynamic_ncols=True)
        run.model.train()
        resumed = epoch == run.position.epoch  # the steps a resumed epoch already took count in its loss
        loss_sum, n_windows = (run.position.loss_sum, run.position.windows) if resumed else (0.0, 0)
        timed_windows, t_start = 0, time.perf_counter()
        for batch in bar:
            if config.max_steps is not None and global_step >= config.max_steps:
                break
            out = predict_batch(run.model, batch, device=run.device, amp_dtype=run.amp_dtype, cache=run.cache,
                                episode_ids=run.data.train_set.episode_ids, call=run.step_model, augment=run.augment,
                                state_noise=config.state_noise, generator=run.aug_generator)
            loss = run.loss(out, window_states(batch))
            if not torch.isfinite(loss):
                raise TrainingError(f"non-finite loss at epoch {epoch}, step {step_in_epoch} (global {global_step})")
            run.optimizer.zero_grad(set_to_none=True)
            loss.backward()
            run.optimizer.step()
            global_step += 1
            step_in_epoch += 1
            loss_sum += loss.item() * len(out.pred)
            n_windows += len(out.pred)
            timed_windows += len(out.pred)
            rate = timed_windows * run.world / (time.perf_counter() - t_start)
            bar.set_postfix(loss=f"{loss.item():.4f}", windows_s=f"{rate:.2f}")
            if run.rank == 0:
                run.metrics.step(global_step, loss=loss.item(), samples_per_s=rate)
        bar.close()
        if step_in_epoch < n_steps:  # stopped by max_steps: save where we are and leave
            run.save_last(Position(epoch=epoch, step_in_epoch=step_in_epoch, global_step=global_step, loss_sum=loss_sum,
                                   windows=n_windows), {**run.summary, "stopped_at_step": global_step})  # fmt: skip
            break
        run.end_epoch(epoch, {"epoch": epoch, "global_step": global_step, "train_loss": loss_sum / max(n_windows, 1),
                              "windows_per_s": timed_windows * run.world / (time.perf_counter() - t_start),
                              "lr": run.optimizer.param_groups[0]["lr"]})
    run.metrics.close()
    return run.dir
