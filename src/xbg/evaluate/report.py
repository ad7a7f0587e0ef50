"""``eval_report.json``: per-behaviour rates with intervals, false triggers, blending, provenance.

The JSON is the machine-readable record of an evaluation; ``xbg.evaluate.html`` renders the
same dict (plus the trials' frame thumbnails) into a self-contained page.
"""

from __future__ import annotations

import subprocess
import time
from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from xbg import __version__
from xbg.dataset.atomic import write_bytes_atomic, write_json_atomic
from xbg.evaluate.belief import read_as_counts
from xbg.evaluate.stats import Rate, rate_of, time_summary
from xbg.evaluate.trial import SUCCESS, TrialResult
from xbg.spec.behaviours import BEHAVIOURS, INTERACTIVE

REPORT_SCHEMA = "xbg.eval_report/1"
NON_INTERACTIVE: tuple[str, ...] = tuple(b for b in BEHAVIOURS if b not in INTERACTIVE)
"""Scenes where the right response is none: any response there is a false trigger."""


def code_version() -> str:
    """``xbg <version>`` plus the git commit (and ``-dirty``) when run from a checkout."""
    here = Path(__file__).resolve().parent
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "--short=12", "HEAD"], cwd=here, capture_output=True, text=True, timeout=5
        )
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=here, capture_output=True, text=True, timeout=5,
        )  # fmt: skip
    except (OSError, subprocess.SubprocessError):
        return f"xbg {__version__}"
    if commit.returncode != 0:
        return f"xbg {__version__}"
    suffix = "-dirty" if dirty.stdout.strip() else ""
    return f"xbg {__version__} (git {commit.stdout.strip()}{suffix})"


def behaviour_summary(trials: Sequence[TrialResult]) -> dict[str, Any]:
    """``{"successes", "trials", "rate", "wilson95", "failures", "response_time_s", "measures"}`` of
    one behaviour; ``measures`` summarises each continuous measure over every trial that has
    it, succeeded or not (``time_summary``'s keys, in the measure's unit)."""
    summary = rate_of([t.success for t in trials]).to_json()
    summary["failures"] = dict(Counter(t.reason for t in trials if t.reason != SUCCESS))
    summary["response_time_s"] = time_summary([t.response_time_s for t in trials if t.success])
    names = sorted({name for t in trials for name in t.measures})
    summary["measures"] = {name: time_summary([t.measures[name] for t in trials if name in t.measures]) for name in names}
    return summary


def build_report(
    trials: Sequence[TrialResult],
    *,
    policy: str,
    checkpoints: Sequence[str] = (),
    config: dict[str, Any] | None = None,
    selection: dict[str, Any] | None = None,
    blending: dict[str, Any] | None = None,
    ablation: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """The report dict of one policy's trials.

    ``behaviours`` holds every evaluated scene type; for ``idle``/``passerby`` a success
    means "did nothing". ``false_trigger_rate`` pools those scenes. ``mean_rate`` is the
    unweighted mean over the interactive behaviours evaluated. ``selection`` states how the
    checkpoint was chosen among several (``{"rule", "candidates", "selected"}``).
    ``read_as`` counts, per scene type, the behaviour the network's behaviour head read its
    trials as (``xbg.evaluate.belief``; None for policies without one).
    """
    by_behaviour: dict[str, list[TrialResult]] = {}
    for t in trials:
        by_behaviour.setdefault(t.behaviour, []).append(t)
    order = [b for b in BEHAVIOURS if b in by_behaviour] + sorted(set(by_behaviour) - set(BEHAVIOURS))
    behaviours = {b: behaviour_summary(by_behaviour[b]) for b in order}
    interactive_rates = [behaviours[b]["rate"] for b in INTERACTIVE if b in behaviours]
    quiet = [t for t in trials if t.behaviour in NON_INTERACTIVE]
    false_trigger = Rate(successes=sum(not t.success for t in quiet), trials=len(quiet)).to_json()
    false_trigger["false_triggers"] = false_trigger.pop("successes")
    return {
        "schema": REPORT_SCHEMA,
        "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "code_version": code_version(),
        "policy": policy,
        "checkpoints": list(checkpoints),
        "selection": selection,
        "config": config or {},
        "behaviours": behaviours,
        "mean_rate": sum(interactive_rates) / len(interactive_rates) if interactive_rates else None,
        "false_trigger_rate": false_trigger,
        "read_as": read_as_counts(trials),
        "blending": blending,
        "ablation": ablation,
        "trials": [t.to_json() for t in trials],
    }


def write_report(out_dir: Path, report: dict[str, Any], trials: Sequence[TrialResult]) -> tuple[Path, Path]:
    """Write ``eval_report.json`` and ``eval_report.html`` atomically into ``out_dir``."""
    from xbg.evaluate.html import render_html

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    json_path = out_dir / "eval_report.json"
    html_path = out_dir / "eval_report.html"
    write_json_atomic(json_path, report)
    write_bytes_atomic(html_path, render_html(report, trials).encode("utf-8"))
    for path in (json_path, html_path):
        path.chmod(0o644)  # the temp file behind the atomic write is private (0600)
    return json_path, html_path
