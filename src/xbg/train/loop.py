"""The training loop, top to bottom: data, model, resume, epochs of steps, validation,
checkpoints, and optionally the average of the last epochs' weights (``RUN/average``). One
function for every variant (rgbd / rgb / depth) and preset.

Single process: ``xbg train --config configs/paper.yaml``. Several GPUs (DDP, one process per
GPU, ``DistributedSampler`` with ``set_epoch``):
``torchrun --standalone --nproc_per_node=2 -m xbg.cli.main train --config configs/paper.yaml``.
The batch size is per process; rank 0 validates and writes every file (its ``train_loss`` is
the mean over its own shard). Checked on CPU with the gloo backend and 2 processes.
"""

from __future__ import annotations

import dataclasses
import math
import os
import random
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.distributed as dist
from torch.utils.data import DataLoader, DistributedSampler

from xbg.dataset.atomic import write_bytes_atomic, write_json_atomic
from xbg.dataset.reader import Dataset
from xbg.dataset.stats import compute_stats
from xbg.model.averaging import mean_weights
from xbg.model.checkpoint import save_checkpoint
from xbg.model.xbg_net import XBGNet
from xbg.spec.errors import DataError, XbgError
from xbg.train.augment import RgbAugment
from xbg.train.batch import predict_batch, resize_frames, window_states
from xbg.train.config import TrainConfig
from xbg.train.feature_cache import FeatureCache, cache_key
from xbg.train.keyframes import chunk_loss, horizon_weights, keyframe_weights, weighted_loss
from xbg.train.metrics import MetricsLog
from xbg.train.schedule import scheduled_lr
from xbg.train.state import Position, TrainState, load_train_state, restore_rng, save_train_state
from xbg.train.validate import validate
from xbg.train.walk_decision import WalkScale, decision_loss
from xbg.windows.dataset import DistinctBatches, WindowDataset, failed_demonstrations, image_bytes, split_episodes
from xbg.windows.index import grouped_order

# Settings that may change between a run and its resumption without changing the result.
# ``out`` too: a run directory moved or copied elsewhere resumes there.
RESUMABLE_CHANGES = ("out", "epochs", "max_steps", "progress", "tensorboard", "num_workers", "feature_cache_dir",
                     "in_memory_gb", "average_last_epochs")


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
    fast = getattr(torch.cpu, "_is_amx_tile_supported", lambda: False)() or getattr(
        torch.cpu, "_is_avx512_bf16_supported", lambda: False
    )()
    return torch.bfloat16 if fast else None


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
    # A setting added after the run was saved is absent there: its default is what ran.
    saved = {k: v for k, v in {**TrainConfig().to_json(), **state.config}.items() if k not in RESUMABLE_CHANGES}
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


def train(config: TrainConfig, *, resume: bool = False) -> Path:
    """Train ``config.model`` on ``config.dataset``; returns the run directory."""
    # --- processes and devices -------------------------------------------------------------
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world > 1 and not dist.is_initialized():
        dist.init_process_group(backend="nccl" if torch.cuda.is_available() else "gloo")
    rank = dist.get_rank() if world > 1 else 0
    device = pick_device(config.device, int(os.environ.get("LOCAL_RANK", "0")))
    if device.type == "cuda":
        torch.cuda.set_device(device)
    amp_dtype = autocast_dtype(config.precision, device)
    run_dir = Path(config.out)
    run_dir.mkdir(parents=True, exist_ok=True)
    state = resumable_state(run_dir, config) if resume else None  # before the data: fail fast

    # --- data: split by episode, statistics from the training episodes only ----------------
    dataset = Dataset(Path(config.dataset))
    spec = dataset.spec
    skipped = failed_demonstrations(dataset) if config.skip_failed_demos else []
    if skipped and rank == 0:
        print(f"[train] left out {len(skipped)} failed demonstration(s): {', '.join(skipped)}", flush=True)
    train_ids, val_ids = split_episodes(dataset, val_fraction=config.val_fraction, seed=config.seed, exclude=skipped)
    stats = compute_stats([dataset.episode(e) for e in train_ids], spec)
    in_memory = image_bytes(dataset, train_ids + val_ids) <= config.in_memory_gb * 1e9
    train_set = WindowDataset(dataset, train_ids, stats, config.window, in_memory=in_memory,
                              chunk_steps=config.model.chunk_steps)
    val_set = WindowDataset(dataset, val_ids, stats, config.window, in_memory=in_memory) if val_ids else None
    if len(train_set) == 0:
        raise DataError("no training windows (episodes shorter than one window + lookahead?)", source=str(dataset.root))
    if config.model.state_dim != spec.state_dim or config.model.target_dim != spec.target_dim:
        raise TrainingError(f"model dims {config.model.state_dim}/{config.model.target_dim} != robot {spec.state_dim}/{spec.target_dim}")

    # --- model, optimiser, augmentation, RNG ------------------------------------------------
    random.seed(config.seed)
    np.random.seed(config.seed)
    torch.manual_seed(config.seed)
    model = XBGNet(config.model).to(device)
    walk = WalkScale.from_stats(stats, spec) if config.model.walk_decision else None
    if walk is not None:
        model.walk_rest_z.copy_(walk.rest_z)
    if config.channels_last:
        model.set_channels_last()
    calibrated = 0
    if model.backbone is not None and config.model.backbone.weights is None:  # (a resume then loads its own)
        calibrated = model.backbone.calibrate_batchnorm(calibration_images(train_set, device, config.model.image_size))
    params = [p for p in model.parameters() if p.requires_grad]
    optimizer = torch.optim.Adam(params, lr=config.lr)
    augment = RgbAugment(config.augment, image_size=config.model.image_size) if config.augment.enabled else None
    aug_generator = torch.Generator().manual_seed(config.seed + 1)
    if model.branch_generator is not None:  # apart from the loaders' seed + epoch
        model.branch_generator.manual_seed(config.seed + 100_003)
    position, history = Position(epoch=0, step_in_epoch=0, global_step=0), []

    # --- resume: model, optimiser, every RNG, sampler position ------------------------------
    if state is not None:
        model.load_state_dict(state.model_state)
        optimizer.load_state_dict(state.optimizer_state)
        restore_rng(state.rng, aug_generator, branch_generator=model.branch_generator)
        position, history = state.position, state.history

    step_model: torch.nn.Module = model
    if world > 1:
        step_model = torch.nn.parallel.DistributedDataParallel(model, device_ids=[device] if device.type == "cuda" else None)
    if config.compile:
        step_model = torch.compile(step_model)  # type: ignore[assignment]
    cache = FeatureCache(dtype=getattr(torch, config.cache_dtype), device=device) if config.uses_feature_cache else None
    cache_key_ = ""
    if cache is not None and config.feature_cache_dir and model.backbone is not None:
        cache_key_ = cache_key(model.backbone, image_size=config.model.image_size, dtype=cache.dtype)
        cache.load(Path(config.feature_cache_dir), cache_key_)
    metrics = MetricsLog(run_dir, tensorboard=config.tensorboard and rank == 0, history=history)
    summary_base: dict[str, Any] = {
        "backbone_init": config.model.backbone.weights or ("random" if config.model.uses_rgb else "n/a"),
        "backbone_bn_calibrated_on_images": calibrated,
        "backbone_trainable": config.model.backbone.trainable,
        "backbone_bn": config.model.backbone.bn,
        "dataset_image_size": dataset.image_size,
        "resized_to": config.model.image_size if dataset.image_size != config.model.image_size else None,
        "precision": "fp32" if amp_dtype is None else "bf16-autocast",
        "feature_cache": cache is not None,
        "images_in_memory": in_memory,
        "world_size": world,
        "failed_demos_left_out": skipped,
    }
    if rank == 0:
        import yaml

        write_json_atomic(run_dir / "config.json", {**config.to_json(), "resolved": summary_base})
        write_bytes_atomic(run_dir / "config.yaml", yaml.safe_dump(config.to_json(), sort_keys=False).encode())
    ckpt_args: dict[str, Any] = {"stats": stats, "spec": spec, "train_episodes": train_ids, "val_episodes": val_ids,
                                 "window": dataclasses.asdict(config.window)}  # fmt: skip

    def save_last(pos: Position, summary: dict[str, Any]) -> None:
        if rank == 0:
            save_train_state(run_dir / "last", model=model, optimizer=optimizer, aug_generator=aug_generator,
                             branch_generator=model.branch_generator, position=pos, history=metrics.history,
                             config=config.to_json(), checkpoint={**ckpt_args, "epoch": pos.epoch, "summary": summary})

    # --- epochs ---------------------------------------------------------------------------
    from tqdm import tqdm

    global_step = position.global_step
    # The schedule spans ``epochs`` (each deals about as many batches as the first); max_steps
    # only interrupts it, so a resumed run continues the same schedule.
    total_steps = config.epochs * math.ceil(len(epoch_order(train_set, config, epoch=0, rank=rank, world=world))
                                            / config.batch_size)
    for epoch in range(position.epoch, config.epochs):
        order = epoch_order(train_set, config, epoch=epoch, rank=rank, world=world)
        skip = position.step_in_epoch if epoch == position.epoch else 0
        remaining = order[skip * config.batch_size :]
        source: Any
        batching: dict[str, Any]
        if augment is None:  # each batch read as its distinct frames: ~9x fewer images when grouped
            source, batching = DistinctBatches(train_set, remaining, config.batch_size), {"batch_size": None}
        else:  # augmentation draws per window, so it needs the windows
            source, batching = train_set, {"batch_size": config.batch_size, "sampler": remaining}
        loader = DataLoader(source, **batching, num_workers=config.num_workers, pin_memory=device.type == "cuda",
                            # Own generator: creating the iterator must not draw from the global
                            # RNG, or a resumed run would drift from an uninterrupted one.
                            generator=torch.Generator().manual_seed(config.seed + epoch))
        n_steps = math.ceil(len(order) / config.batch_size)
        bar = tqdm(loader, total=n_steps, initial=skip, desc=f"epoch {epoch}", unit="batch",
                   disable=not config.progress or rank != 0, dynamic_ncols=True)
        model.train()
        step_in_epoch, loss_sum, n_windows, t_start = skip, 0.0, 0, time.perf_counter()
        for batch in bar:
            if config.max_steps is not None and global_step >= config.max_steps:
                break
            out = predict_batch(model, batch, device=device, image_size=config.model.image_size,
                                amp_dtype=amp_dtype, cache=cache, episode_ids=train_ids,
                                call=step_model, augment=augment, generator=aug_generator,
                                state_dropout=config.state_dropout, state_noise=config.state_noise,
                                behaviour=config.behaviour_weight > 0,
                                raw=walk is not None or config.model.chunk_steps > 1,
                                branches=config.model.walk_branch)
            pred, target = out.pred, out.target

            # The keyframe weights depend on the batch only: computed once, shared by both heads.
            weights = None
            if config.keyframe_weight > 0:
                states = window_states(batch).to(target.device)
                if target.dim() == 3:  # an action chunk: every horizon weighted by its own extrapolation
                    weights = horizon_weights(states, target, lookaheads=train_set.chunk_lookaheads,
                                              n_currents=spec.n_currents, strength=config.keyframe_weight)
                else:
                    weights = keyframe_weights(states, target, n_currents=spec.n_currents,
                                               lookahead_steps=config.window.lookahead_steps,
                                               strength=config.keyframe_weight)

            def output_loss(pred: torch.Tensor, walk_weight: float) -> torch.Tensor:
                if target.dim() == 3:
                    return chunk_loss(pred, target, weights, loss=config.loss, walk_weight=walk_weight)
                if walk is None:
                    return weighted_loss(pred, target, weights, loss=config.loss, walk_weight=walk_weight)
                return decision_loss(pred, target, weights, walk=walk, loss=config.loss, walk_weight=walk_weight)

            if config.model.walk_branch:  # the branch reads detached features: its loss trains it alone
                pred, branch = pred.unbind(1)
                loss = output_loss(pred, config.walk_weight) + output_loss(branch, config.walk_branch_weight)
            else:
                loss = output_loss(pred, config.walk_weight)
            if out.behaviour_loss is not None:
                loss = loss + config.behaviour_weight * out.behaviour_loss
            if not torch.isfinite(loss):
                raise TrainingError(f"non-finite loss at epoch {epoch}, step {step_in_epoch} (global {global_step})")
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            for group in optimizer.param_groups:
                group["lr"] = scheduled_lr(config.lr, schedule=config.lr_schedule, step=global_step, total_steps=total_steps)
            optimizer.step()
            global_step += 1
            step_in_epoch += 1
            loss_sum += loss.item() * len(pred)
            n_windows += len(pred)
            rate = n_windows * world / (time.perf_counter() - t_start)
            bar.set_postfix(loss=f"{loss.item():.4f}", windows_s=f"{rate:.2f}")
            if rank == 0:
                metrics.step(global_step, loss=loss.item(), samples_per_s=rate)
        bar.close()
        if step_in_epoch < n_steps:  # stopped by max_steps: save where we are and leave
            save_last(Position(epoch=epoch, step_in_epoch=step_in_epoch, global_step=global_step),
                      {**summary_base, "stopped_at_step": global_step})
            metrics.close()
            return run_dir

        # --- end of epoch: validation per output group, checkpoint kept for every epoch -----
        row: dict[str, Any] = {"epoch": epoch, "global_step": global_step,
                               "train_loss": loss_sum / max(n_windows, 1),
                               "windows_per_s": n_windows * world / (time.perf_counter() - t_start),
                               "lr": optimizer.param_groups[0]["lr"]}
        if rank == 0 and val_set is not None:
            row.update(validate(model, val_set, val_ids, spec=spec, device=device, batch_size=config.batch_size,
                                amp_dtype=amp_dtype, cache=cache, image_size=config.model.image_size))
        if rank == 0:
            metrics.epoch(row)
            summary = {**summary_base, **row}
            save_checkpoint(run_dir / f"epoch_{epoch}", model, epoch=epoch, summary=summary, **ckpt_args)
            save_last(Position(epoch=epoch + 1, step_in_epoch=0, global_step=global_step), summary)
            if cache is not None and cache_key_ and cache.misses and epoch == position.epoch:  # all frames seen
                cache.save(Path(config.feature_cache_dir or ""), cache_key_)
        if world > 1:
            dist.barrier()
    if rank == 0 and config.average_last_epochs:
        # Read back from the epoch directories, so a resumed run averages the same weights.
        roots = [run_dir / f"epoch_{e}" for e in range(max(config.epochs - config.average_last_epochs, 0), config.epochs)]
        model.load_state_dict(mean_weights(roots))
        row = {"averaged": [r.name for r in roots], "global_step": global_step}
        if val_set is not None:
            row.update(validate(model, val_set, val_ids, spec=spec, device=device, batch_size=config.batch_size,
                                amp_dtype=amp_dtype, cache=cache, image_size=config.model.image_size))
        save_checkpoint(run_dir / "average", model, epoch=config.epochs - 1, summary={**summary_base, **row}, **ckpt_args)
    metrics.close()
    return run_dir
