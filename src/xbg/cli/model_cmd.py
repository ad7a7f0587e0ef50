"""``xbg model summary``: the network's layer table, parameter counts and FLOPs per frame."""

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
