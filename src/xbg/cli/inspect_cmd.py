"""``xbg inspect DATASET``: human-readable summary, ``--json`` for machines, ``--plot``."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def add_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser("inspect", help="summarise an episode dataset")
    p.add_argument("dataset", type=Path)
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument("--plot", type=Path, metavar="OUT.png", help="plot one episode's signals and frames")
    p.add_argument("--episode", help="episode id to plot (default: the first)")
    p.add_argument("--verify", action="store_true",
                   help="check every episode's stored files against its integrity record, checksums included "
                        "(opening an episode checks their presence and sizes only); exit 2 if any differs")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from xbg.dataset.plot import plot_episode
    from xbg.dataset.reader import Dataset
    from xbg.dataset.summary import dataset_summary, format_summary
    from xbg.spec.errors import XbgError

    try:
        ds = Dataset(args.dataset)
        if args.verify:
            return _verify(ds)
        summary = dataset_summary(ds)
        print(json.dumps(summary, indent=2) if args.json else format_summary(summary))
        if args.plot:
            if not ds.episodes:
                raise XbgError(f"{args.dataset}: no episode to plot")
            ep = ds.episode(args.episode) if args.episode else ds.episodes[0]
            print(f"plot written to {plot_episode(ds, ep, args.plot)}", file=sys.stderr)
    except XbgError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


def _verify(dataset: object) -> int:
    """Print one line per episode (ok, its problems, or no record) and return 0 or 2."""
    bad = unrecorded = 0
    episodes = dataset.episodes  # type: ignore[attr-defined]
    for ep in episodes:
        problems = ep.verify(checksums=True)
        if ep.integrity is None:
            unrecorded += 1
            print(f"{ep.episode_id}: no integrity record (written by an older xbg): not verifiable")
        elif problems:
            bad += 1
            for line in problems:
                print(f"{ep.episode_id}: {line}", file=sys.stderr)
        else:
            print(f"{ep.episode_id}: ok")
    print(f"{len(episodes) - bad - unrecorded} of {len(episodes)} episodes verified, {bad} damaged, {unrecorded} without a record")
    return 2 if bad else 0
