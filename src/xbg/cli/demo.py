"""``xbg demo``: the embedded default, end to end (placeholder until the simulator lands)."""

from __future__ import annotations

import argparse


def add_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("demo", help="run the whole system on its embedded default")
    p.add_argument("--out", default="demo_out", help="output directory")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from xbg.demo import run_demo

    return run_demo(args.out)
