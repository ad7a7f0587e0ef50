"""``xbg train --config FILE.yaml [overrides]``: train the XBG network on an episode dataset.

Every ``TrainConfig`` setting can be given without editing a YAML file: the common ones as
flags, any one as ``--set KEY=VALUE`` (dotted keys for the sections: ``model.chunk_steps=10``,
``model.backbone.trainable=true``, ``window.lookahead_steps=5``, ``augment.p=0.5``), checked
against the config's dataclasses (an unknown key or a value of the wrong type is an error).

Multi-GPU: ``torchrun --standalone --nproc_per_node=N -m xbg.cli.main train --config ...``
(batch size is per GPU).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from xbg.cli.arguments import COUNT, FRACTION, NONNEGATIVE, POSITIVE, device



def add_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("train", help="train the XBG network (paper defaults: Adam 3e-4, batch 64, 20 epochs)")
    p.add_argument("--config", default=None, help="YAML config (see configs/); flags below override it")
    p.add_argument("--dataset", help="episode dataset directory")
    p.add_argument("--out", help="run directory")
    p.add_argument("--variant", choices=["rgbd", "rgb", "depth"])
    p.add_argument("--preset", choices=["paper", "small"], help="small = 96 px CPU quick start, not the paper's network")
    p.add_argument("--epochs", type=COUNT)
    p.add_argument("--batch-size", type=COUNT)
    p.add_argument("--lr", type=POSITIVE)
    p.add_argument("--walk-weight", type=POSITIVE,
                   help="loss weight of each walking value relative to a joint (4: a walking network, README)")
    p.add_argument("--seed", type=NONNEGATIVE)
    p.add_argument("--val-fraction", type=FRACTION)
    p.add_argument("--keep-failed-demos", action="store_true",
                   help="also train on demonstrations the simulator scored as failed (left out by default)")
    p.add_argument("--max-steps", type=COUNT, help="stop after this many optimiser steps (state saved in RUN/last)")
    p.add_argument("--backbone-weights", help="YOLOv8n safetensors from `xbg weights import`, or 'none' (random init)")
    p.add_argument("--backbone-trainable", action="store_true", default=None, help="fine-tune the backbone")
    p.add_argument("--backbone-bn", choices=["eval", "train"], help="'train' reproduces the reference's BN drift")
    p.add_argument("--augment", choices=["off", "frame", "window"], help="RGB augmentation, one draw per frame or window")
    p.add_argument("--precision", choices=["auto", "fp32", "bf16"])
    p.add_argument("--device", type=device, help="auto, cpu, cuda or cuda:N")
    p.add_argument("--compile", action="store_true", default=None, help="torch.compile the model")
    p.add_argument("--no-feature-cache", action="store_true", help="recompute frozen backbone features every step")
    p.add_argument("--feature-cache-dir", help="save/load frozen-backbone features here, shared between runs")
    p.add_argument("--num-workers", type=NONNEGATIVE)
    p.add_argument("--resume", action="store_true", help="continue from RUN/last (exact: model, optimiser, RNG, position)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace a run already in --out (without it, or --resume, such a directory is refused)")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--set", action="append", type=setting, default=[], metavar="KEY=VALUE", dest="settings",
                   help="any training setting (a TrainConfig field; dotted for a section, e.g. model.chunk_steps=10, "
                        "window.steps=16, model.backbone.trainable=true), VALUE as JSON, else a string; "
                        "repeatable, applied after the flags above")  # fmt: skip
    p.set_defaults(func=run)


def setting(text: str) -> tuple[tuple[str, ...], Any]:
    """One ``KEY=VALUE`` of ``--set``: the dotted key's parts and the value read as JSON (a bare
    word such as ``rgb`` as itself). Keys and types are checked when the config is built."""
    import json

    key, sep, raw = text.partition("=")
    parts = tuple(key.split("."))
    if not sep or not all(parts):
        raise argparse.ArgumentTypeError(f"{text!r}: expected KEY=VALUE, e.g. epochs=2 or model.chunk_steps=10")
    try:
        value = json.loads(raw)
    except json.JSONDecodeError:
        value = raw
    return parts, value


def overrides_from_args(args: argparse.Namespace) -> dict[str, Any]:
    """Nested config overrides from the flags that were given."""
    out: dict[str, Any] = {}
    for key in ("dataset", "out", "epochs", "batch_size", "lr", "walk_weight", "seed", "val_fraction",
                "max_steps", "precision", "device", "compile", "num_workers", "feature_cache_dir"):
        if getattr(args, key) is not None:
            out[key] = getattr(args, key)
    model: dict[str, Any] = {}
    if args.variant:
        model["variant"] = args.variant
    if args.preset:
        model["preset"] = args.preset
    backbone: dict[str, Any] = {}
    if args.backbone_weights is not None:
        backbone["weights"] = None if args.backbone_weights.lower() == "none" else args.backbone_weights
    if args.backbone_trainable:
        backbone["trainable"] = True
    if args.backbone_bn:
        backbone["bn"] = args.backbone_bn
    if backbone:
        model["backbone"] = backbone
    if model:
        out["model"] = model
    if args.augment:
        out["augment"] = {"enabled": args.augment != "off", **({"per": args.augment} if args.augment != "off" else {})}
    if args.no_feature_cache:
        out["feature_cache"] = "off"
    if args.keep_failed_demos:
        out["skip_failed_demos"] = False
    if args.no_progress:
        out["progress"] = False
    for parts, value in args.settings:
        section = out
        for part in parts[:-1]:
            section = section.setdefault(part, {})
            if not isinstance(section, dict):
                raise ValueError(f"--set {'.'.join(parts)}: {part!r} is a setting, not a section")
        section[parts[-1]] = value
    return out


def run(args: argparse.Namespace) -> int:
    import os

    from xbg.spec.errors import XbgError
    from xbg.train.config import load_config
    from xbg.train.loop import train

    try:
        config = load_config(args.config, overrides_from_args(args))
    except (OSError, ValueError, TypeError) as exc:  # a missing file, an unknown key, a bad value
        print(f"error: bad config {args.config or '(defaults)'}: {exc}")
        return 2
    if not config.dataset:
        print("error: no dataset given (--dataset or `dataset:` in the config)")
        return 2
    quiet = os.environ.get("RANK", "0") != "0"  # under torchrun only rank 0 talks
    if config.model.uses_rgb and config.model.backbone.weights is None and not quiet:
        print("note: YOLOv8n backbone randomly initialised (no weights file); the paper uses COCO weights "
              "(convert once with `xbg weights import yolov8n.pt weights/yolov8n_backbone.safetensors`)")
    if config.model.preset == "small" and not quiet:
        print("note: preset 'small' is a reduced CPU network, not the paper's")
    try:
        run_dir = train(config, resume=args.resume, overwrite=args.overwrite)
    except XbgError as exc:
        print(f"error: {exc}")
        return 2
    if not quiet:
        policy = write_run_policy(Path(run_dir))
        print(f"run written to {run_dir} (checkpoints epoch_<k>/, resumable state last/, metrics.csv); "
              f"its policy: {policy} (xbg eval --policy / xbg run --policy)")
    return 0


def write_run_policy(run_dir: Path) -> Path:
    """``RUN/policy.json``: the run's newest epoch with the default schedule and gate (pair it
    with a walking network through ``xbg policy``)."""
    from xbg.evaluate.experiment import expand_checkpoints
    from xbg.runtime.policy_spec import POLICY_FILE, PolicySpec

    PolicySpec(checkpoint=expand_checkpoints((run_dir,))[-1]).write(run_dir / POLICY_FILE)
    return run_dir / POLICY_FILE
