"""``xbg`` entry point: builds the sub-command parser and dispatches.

Each sub-command lives in its own module with ``add_parser(subparsers)``, which registers
its arguments and sets ``func`` (a callable taking the parsed namespace and returning an
exit code). Heavy imports (torch, mujoco) happen inside ``func``, so ``xbg --help`` is fast.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

from xbg import __version__
from xbg.cli import (augment, demo, eval_cmd, eval_runs, ingest, inspect_cmd, model_cmd, policy_cmd, run, sim, train,
                     weights)

COMMANDS = [ingest, inspect_cmd, sim, train, model_cmd, weights, augment, policy_cmd, eval_cmd, eval_runs, run, demo]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="xbg", description="eXteroceptive Behaviour Generation")
    parser.add_argument("--version", action="version", version=f"xbg {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module in COMMANDS:
        module.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    # Headless rendering unless the user chose a GL backend (read when mujoco is imported).
    os.environ.setdefault("MUJOCO_GL", "egl")
    code: int = args.func(args)
    return code


if __name__ == "__main__":
    sys.exit(main())
