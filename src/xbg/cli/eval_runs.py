"""``xbg eval-runs REPORT_OR_DIR ...``: several training runs' evaluations side by side, with
the mean over runs, the spread between them and a 95 % t-interval (``xbg.evaluate.runs``)."""

from __future__ import annotations

import argparse


def add_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("eval-runs", help="summarise eval reports of several training runs: mean, SD, t-interval")
    p.add_argument("reports", nargs="+", help="eval_report.json files or directories holding them; "
                                              "reports of one checkpoint are pooled")  # fmt: skip
    p.add_argument("--out", default=None, help="also write the summary as JSON here")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import sys
    from pathlib import Path

    from xbg.dataset.atomic import write_json_atomic
    from xbg.evaluate.runs import format_runs, load_runs, summarise_runs
    from xbg.spec.errors import XbgError

    try:
        summary = summarise_runs(load_runs([Path(p) for p in args.reports]))
    except XbgError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    print(format_runs(summary))
    if args.out:
        write_json_atomic(Path(args.out), summary)
        print(f"summary: {args.out}")
    return 0
