"""``xbg eval-runs REPORT_OR_DIR ... [--against REPORT_OR_DIR ...]``: several training runs'
evaluations side by side, with the mean over runs, the spread between them and a 95 %
t-interval; with ``--against``, a second group compared with the first at the network level
(``xbg.evaluate.runs.compare_groups``); with ``--ensembles``, each ensemble against its own
networks evaluated alone, paired (``xbg.evaluate.runs.compare_ensembles``). ``xbg eval-runs --rgb ... --depth ... --rgbd ...``:
the paper's Table I from several networks per input variant, with the paper's ordering
tested pair by pair (``xbg.evaluate.runs.ablation_runs``)."""

from __future__ import annotations

import argparse


def add_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("eval-runs", help="summarise eval reports of several training runs: mean, SD, t-interval")
    p.add_argument("reports", nargs="*", help="eval_report.json files or directories holding them; "
                                              "reports of one checkpoint are pooled")  # fmt: skip
    p.add_argument("--against", nargs="+", default=None, metavar="REPORT_OR_DIR",
                   help="a second group of runs (e.g. a changed recipe), compared with the first network by network: "
                        "difference of means with a Welch t-interval and a nested bootstrap, resolved or not")  # fmt: skip
    p.add_argument("--ensembles", nargs="+", default=None, metavar="REPORT_OR_DIR",
                   help="ensembles' reports (xbg policy --checkpoint A B ...), each compared with its own networks "
                        "found among REPORTS (each evaluated alone on the same trials): the gain of averaging, paired "
                        "over ensembles, with a t-interval and a nested bootstrap, resolved or not")  # fmt: skip
    for variant in ("rgb", "depth", "rgbd"):
        p.add_argument(f"--{variant}", nargs="+", default=None, metavar="REPORT_OR_DIR",
                       help=f"instead of REPORTS: the {variant} networks' reports, for the network-level Table I")  # fmt: skip
    p.add_argument("--out", default=None, help="also write the summary as JSON here")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import sys
    from pathlib import Path

    from xbg.dataset.atomic import write_json_atomic
    from xbg.evaluate.runs import (ablation_runs, compare_ensembles, compare_groups, format_ablation_runs,
                                   format_comparison, format_ensembles, format_runs, load_runs, summarise_runs)
    from xbg.spec.errors import XbgError

    variants = {v: getattr(args, v) for v in ("rgb", "depth", "rgbd") if getattr(args, v)}
    if variants and (args.reports or args.against or args.ensembles):
        print("xbg eval-runs takes REPORTS [--against ... | --ensembles ...] or the ablation's --rgb/--depth/--rgbd "
              "groups, not both", file=sys.stderr)  # fmt: skip
        return 2
    if args.against and args.ensembles:
        print("xbg eval-runs takes --against or --ensembles, not both", file=sys.stderr)
        return 2
    if not variants and not args.reports:
        print("xbg eval-runs needs REPORTS (eval_report.json files or directories) or --rgb/--depth/--rgbd groups",
              file=sys.stderr)  # fmt: skip
        return 2
    try:
        if variants:
            summary = ablation_runs({v: load_runs([Path(p) for p in paths]) for v, paths in variants.items()})
            text = format_ablation_runs(summary)
        elif args.against:
            runs, against = load_runs([Path(p) for p in args.reports]), load_runs([Path(p) for p in args.against])
            summary = {"reports": summarise_runs(runs), "against": summarise_runs(against),
                       "comparison": compare_groups(runs, against)}  # fmt: skip
            text = ("reports:\n" + format_runs(summary["reports"]) + "\nagainst:\n" + format_runs(summary["against"])
                    + "\n" + format_comparison(summary["comparison"]))  # fmt: skip
        elif args.ensembles:
            summary = compare_ensembles(load_runs([Path(p) for p in args.reports]), load_runs([Path(p) for p in args.ensembles]))
            text = format_ensembles(summary)
        else:
            summary = summarise_runs(load_runs([Path(p) for p in args.reports]))
            text = format_runs(summary)
    except XbgError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    print(text)
    if args.out:
        write_json_atomic(Path(args.out), summary)
        print(f"summary: {args.out}")
    return 0
