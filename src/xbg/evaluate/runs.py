"""Across training runs: pool each run's reports, then summarise the spread between runs.

A Wilson interval covers the trials of one network. Networks trained from the same settings
with another seed differ by much more than that: in this project's demo, the same data with
training seeds 0 and 1 scored 62 % and 40 % on 10 held-out trials per scene type. A setting
is therefore judged by its mean over runs and the spread between them, which this module
states (mean, standard deviation, 95 % Student-t interval over runs).

A run is the network a report evaluated (its selected checkpoint). Reports of one run from
several processes (``xbg eval --behaviours ...`` split across cores) are pooled; a trial seen
twice is an error, not a double count.
"""

from __future__ import annotations

import json
import math
import statistics
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from scipy import stats

from xbg.evaluate.belief import read_as_counts
from xbg.evaluate.report import REPORT_SCHEMA, build_report
from xbg.evaluate.stats import Rate
from xbg.evaluate.trial import TrialResult
from xbg.spec.behaviours import BEHAVIOURS, INTERACTIVE
from xbg.spec.errors import DataError


def report_files(paths: Sequence[Path]) -> list[Path]:
    """``eval_report.json`` files: each path is one, or a directory searched recursively."""
    found: list[Path] = []
    for path in map(Path, paths):
        if path.is_dir():
            inside = sorted(path.rglob("eval_report.json"))
            if not inside:
                raise DataError("no eval_report.json inside", source=str(path))
            found += inside
        elif path.is_file():
            found.append(path)
        else:
            raise DataError("no such report file or directory", source=str(path))
    return found


def run_of(report: Mapping[str, Any]) -> str:
    """The network a report evaluated: the selected checkpoint, else the policy's name; with
    the walking network that sent its walking values, if any."""
    selection = report.get("selection") or {}
    run = str(selection.get("selected") or (report.get("checkpoints") or [None])[0] or report["policy"])
    walking = (report.get("config") or {}).get("walking_checkpoint")
    return f"{run} + walking {walking}" if walking else run


def load_runs(paths: Sequence[Path]) -> dict[str, list[TrialResult]]:
    """Trials per run from report files or directories, in the order first met."""
    runs: dict[str, list[TrialResult]] = {}
    seen: dict[tuple[str, str, int], Path] = {}
    for path in report_files(paths):
        try:
            report = json.loads(path.read_text())
        except ValueError as exc:
            raise DataError(f"not JSON ({exc})", source=str(path)) from None
        if report.get("schema") != REPORT_SCHEMA:
            raise DataError(f"schema {report.get('schema')!r}, expected {REPORT_SCHEMA!r}", source=str(path))
        run = run_of(report)
        for i, row in enumerate(report.get("trials", [])):
            try:
                trial = TrialResult(**row)
            except (TypeError, ValueError) as exc:
                raise DataError(f"trial {i} is not a trial row ({exc})", source=str(path)) from None
            key = (run, trial.behaviour, trial.seed)
            if key in seen:
                raise DataError(f"trial {trial.behaviour}/{trial.seed} of {run} is also in {seen[key]}", source=str(path))
            seen[key] = path
            runs.setdefault(run, []).append(trial)
    return runs


def summarise_runs(runs: Mapping[str, Sequence[TrialResult]]) -> dict[str, Any]:
    """Per-run rates and the across-run mean, SD and 95 % t-interval of the mean success.

    Returns ``{"runs": [{"run", "mean_rate", "false_trigger_rate", "behaviours": {b:
    [successes, trials]}}], "across": {"n_runs", "mean", "sd", "t95", "pooled": {b: Rate
    JSON}, "read_as": the behaviour-head readings counted over every run (None without)}}``.
    Every run must have evaluated the same interactive behaviours.
    """
    if not runs:
        raise ValueError("no run to summarise")
    rows, pooled = [], {}
    for name, trials in runs.items():
        report = build_report(trials, policy=name)
        rows.append({
            "run": name, "mean_rate": report["mean_rate"], "false_trigger_rate": report["false_trigger_rate"]["rate"],
            "behaviours": {b: [v["successes"], v["trials"]] for b, v in report["behaviours"].items()},
        })  # fmt: skip
        for b, (s, n) in rows[-1]["behaviours"].items():
            total = pooled.setdefault(b, [0, 0])
            total[0], total[1] = total[0] + s, total[1] + n
    asked = {name: sorted(b for b in row["behaviours"] if b in INTERACTIVE) for name, row in zip(runs, rows)}
    if len({tuple(v) for v in asked.values()}) > 1:
        raise DataError(f"runs evaluated different interactive behaviours: {asked}; compare like with like")
    means = [row["mean_rate"] for row in rows if row["mean_rate"] is not None]
    n = len(means)
    mean = statistics.fmean(means) if n else None
    sd, t95 = None, None
    if n > 1 and mean is not None:
        sd = statistics.stdev(means)
        half = float(stats.t.ppf(0.975, n - 1)) * sd / math.sqrt(n)
        t95 = [max(0.0, mean - half), min(1.0, mean + half)]

    order = [b for b in BEHAVIOURS if b in pooled] + sorted(set(pooled) - set(BEHAVIOURS))
    return {"runs": rows, "across": {"n_runs": len(rows), "mean": mean, "sd": sd, "t95": t95,
                                     "pooled": {b: Rate(successes=pooled[b][0], trials=pooled[b][1]).to_json()
                                                for b in order},
                                     "read_as": read_as_counts([t for trials in runs.values() for t in trials])}}  # fmt: skip


def format_runs(summary: Mapping[str, Any]) -> str:
    """A plain-text table: one row per run, then the across-run line and the pooled rates."""
    behaviours = list(summary["across"]["pooled"])
    lines = ["  ".join(["mean %".rjust(6), *(b[:10].rjust(10) for b in behaviours), "run"])]
    for row in summary["runs"]:
        cells = [f"{100 * row['mean_rate']:6.1f}" if row["mean_rate"] is not None else "     -"]
        cells += [f"{s}/{n}".rjust(10) for s, n in (row["behaviours"].get(b, (0, 0)) for b in behaviours)]
        lines.append("  ".join([*cells, row["run"]]))
    a = summary["across"]
    if a["sd"] is not None:
        lo, hi = a["t95"]
        lines.append(f"across {a['n_runs']} runs: mean {100 * a['mean']:.1f} %, SD {100 * a['sd']:.1f} points, "
                     f"95 % t-interval {100 * lo:.1f}-{100 * hi:.1f} %")  # fmt: skip
    elif a["mean"] is not None:
        lines.append(f"one run: mean {100 * a['mean']:.1f} % (no spread between runs from one run)")
    pooled = ", ".join(f"{b} {v['successes']}/{v['trials']}" for b, v in a["pooled"].items())
    lines.append(f"pooled over runs: {pooled}")
    for scene, row in (a["read_as"] or {}).items():
        lines.append(f"read as, {scene}: " + ", ".join(f"{r} {n}" for r, n in row.items()))
    return "\n".join(lines)


__all__ = ["format_runs", "load_runs", "report_files", "run_of", "summarise_runs"]
