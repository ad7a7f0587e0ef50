"""``xbg view``: an episode or an evaluation trial as a Rerun recording (``.rrd``)."""

from __future__ import annotations

import argparse
import importlib.util
import json
from pathlib import Path

from xbg.cli.arguments import NONNEGATIVE, device


def add_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("view", help="write an episode or an evaluation trial as a Rerun recording (.rrd)")
    p.add_argument("source", type=Path,
                   help="a dataset directory (with --episode; an xbg run --record dataset too) or an evaluation report "
                        "(eval_report.json or its directory, with --trial)")  # fmt: skip
    p.add_argument("--episode", help="the episode id to show")
    p.add_argument("--trial", type=NONNEGATIVE, help="the trial to run again and show (the # column of the report)")
    p.add_argument("--out", type=Path, default=None,
                   help="the .rrd file (default: EPISODE.rrd, or trial_K.rrd beside the report)")  # fmt: skip
    p.add_argument("--device", default="cpu", type=device, help="torch device for the network (cpu, cuda, cuda:N)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from xbg.evaluate.rerun_view import log_episode, reproduced, view_trial, write_rrd
    from xbg.spec.errors import DataError

    if importlib.util.find_spec("rerun") is None:
        print("xbg view needs rerun-sdk: pip install 'xbg[view]'")
        return 2
    if (args.episode is None) == (args.trial is None):
        print("xbg view needs exactly one of --episode ID (a dataset) or --trial K (an evaluation report)")
        return 2
    if args.episode is not None:
        from xbg.dataset.reader import Dataset

        dataset = Dataset(args.source)
        episode = dataset.episode(args.episode)
        out = args.out or Path(f"{args.episode}.rrd")
        frames = write_rrd(out, args.episode, lambda rec: log_episode(rec, episode, dataset.spec))
        print(f"{args.episode}: {frames} frames")
    else:
        report_path = args.source / "eval_report.json" if args.source.is_dir() else args.source
        try:
            report = json.loads(report_path.read_text())
        except ValueError as exc:
            raise DataError(f"not JSON ({exc})", source=str(report_path)) from None
        out = args.out or report_path.parent / f"trial_{args.trial}.rrd"
        trial, outcome = view_trial(report, args.trial, out, source=str(report_path), device=args.device)
        print(f"trial {args.trial}: {trial.behaviour} seed {trial.seed}: {outcome.reason}"
              + (" (as in the report)" if reproduced(trial.expected, outcome)
                 else f" (the report has {trial.expected['reason']}: not reproduced)"))
    print(f"recording: {out}\nopen it with: rerun {out}")
    return 0

