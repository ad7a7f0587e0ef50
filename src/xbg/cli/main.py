"""``xbg`` entry point: builds the sub-command parser and dispatches.

Each sub-command lives in its own module with ``add_parser(subparsers)``, which registers
its arguments and sets ``func`` (a callable taking the parsed namespace and returning an
exit code). Heavy imports (torch, mujoco) happen inside ``func``, so ``xbg --help`` is fast.

``main`` is the one error boundary: what a user can cause ends in one line on stderr and a
documented exit code (``EXIT_CODES``), never a traceback; ``xbg --debug COMMAND`` re-raises.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

from xbg import __version__
from xbg.spec.errors import XbgError
from xbg.cli import (augment, backbone, demo, eval_cmd, eval_runs, export, ingest, inspect_cmd, model_cmd, policy_cmd, run, serve, sim,
                     train, view, weights)
from xbg.cli.arguments import OneLineParser

EXIT_CODES = {0: "done", 1: "an operating-system error (a missing or unwritable file, a full disk)",
              2: "refused: bad arguments, data, checkpoints or policy files", 130: "interrupted (Ctrl-C)",
              141: "the reader of the output went away (e.g. `| head`)"}
"""What ``xbg`` exits with (a command that finds rejected inputs but keeps the good ones, such
as ``xbg ingest``, says so with 1 too)."""

COMMANDS = [ingest, export, inspect_cmd, sim, train, backbone, model_cmd, weights, augment, policy_cmd, eval_cmd, eval_runs, view, run, serve, demo]


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog="xbg", description="eXteroceptive Behaviour Generation")
    parser.add_argument("--version", action="version", version=f"xbg {__version__}")
    parser.add_argument("--debug", action="store_true", help="show the traceback of an error instead of one line")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module in COMMANDS:
        module.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    # Headless rendering unless the user chose a GL backend. mujoco reads it once, when imported,
    # which building the parser already does (the depth models' names come from xbg.sim); an
    # empty value counts as unset (mujoco would take GLFW, which needs a display).
    if not os.environ.get("MUJOCO_GL"):
        os.environ["MUJOCO_GL"] = "egl"
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except (XbgError, OSError, KeyboardInterrupt) as exc:
        if args.debug:
            raise
        code, message = _one_line(exc)
    if code == 141:  # nobody reads stdout any more: say nothing there, and keep Python quiet at exit
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    else:
        print(f"xbg {args.command}: {message}", file=sys.stderr, flush=True)
    return code


def _one_line(exc: BaseException) -> tuple[int, str]:
    """The exit code and the one line for an error a user can cause (``EXIT_CODES``)."""
    if isinstance(exc, KeyboardInterrupt):
        return 130, "interrupted"
    if isinstance(exc, BrokenPipeError):
        return 141, ""
    if isinstance(exc, XbgError):
        return 2, str(exc)
    assert isinstance(exc, OSError)
    where = f"{exc.filename}: " if exc.filename else ""
    return 1, f"{where}{exc.strerror or exc}"


if __name__ == "__main__":
    sys.exit(main())
