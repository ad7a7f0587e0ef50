"""``xbg model summary``: the network's layer table, parameter counts and FLOPs per frame.
``xbg model average --out DIR CKPT CKPT ...``: one checkpoint, the mean of several of one run."""

from __future__ import annotations

import argparse


def add_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("model", help="inspect the XBG network")
    actions = p.add_subparsers(dest="model_command", required=True, metavar="ACTION")
    s = actions.add_parser("summary", help="layer table with output shapes, parameters and FLOPs")
    s.add_argument("--variant", choices=["rgbd", "rgb", "depth"], default="rgbd")
    s.add_argument("--preset", choices=["paper", "small"], default="paper")
    s.add_argument("--checkpoint", default=None, help="summarise a checkpoint directory instead")
    s.set_defaults(func=run)
    a = actions.add_parser("average", help="write the mean of several checkpoints of one run (weight averaging)")
    a.add_argument("checkpoints", nargs="+", help="checkpoint directories of one training run")
    a.add_argument("--out", required=True, help="checkpoint directory to write")
    a.set_defaults(func=run_average)


def run(args: argparse.Namespace) -> int:
    from xbg.model.config import model_preset
    from xbg.model.summary import format_table
    from xbg.model.xbg_net import XBGNet

    if args.checkpoint:
        from xbg.model.checkpoint import load_checkpoint

        model = load_checkpoint(args.checkpoint).model
    else:
        model = XBGNet(model_preset(args.preset, variant=args.variant))
    print(format_table(model))
    return 0


def run_average(args: argparse.Namespace) -> int:
    import sys
    from pathlib import Path

    from xbg.model.averaging import average_checkpoints
    from xbg.spec.errors import XbgError

    if len(args.checkpoints) < 2:
        print("error: give at least two checkpoints to average", file=sys.stderr)
        return 2
    try:
        out = average_checkpoints([Path(p) for p in args.checkpoints], Path(args.out))
    except XbgError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    print(f"wrote {out}: the mean of {len(args.checkpoints)} checkpoints")
    return 0
