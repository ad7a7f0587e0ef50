"""Across training runs: pool each run's reports, then summarise the spread between runs.

A Wilson interval covers the trials of one network. Networks trained from the same settings
with another seed differ by much more than that: in this project's demo, the same data with
training seeds 0 and 1 scored 62 % and 40 % on 10 held-out trials per scene type. A setting
is therefore judged by its mean over runs and the spread between them, which this module
states (mean, standard deviation, 95 % Student-t interval over runs).

Two groups of runs (a recipe and a change to it) are compared the same way, at the network
level (``compare_groups``): each network's mean is one sample, with a Welch t-interval of the
difference and a nested bootstrap (networks resampled, then each network's trials), and the
difference is called resolved only when the interval excludes zero.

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

import numpy as np
from scipy import stats

from xbg.evaluate.belief import read_as_counts
from xbg.evaluate.paper import PAPER_ORDERING, VARIANT_LABELS, ablation_table, format_table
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


WALKING_SUFFIX = " + walking "
"""How ``run_of`` names the walking network a run sent the walking values of."""


def run_of(report: Mapping[str, Any]) -> str:
    """The network a report evaluated: the selected checkpoint, else the policy's name; with
    the networks it was averaged with (an ensemble) and the walking network that sent its
    walking values, if any."""
    selection = report.get("selection") or {}
    run = str(selection.get("selected") or (report.get("checkpoints") or [None])[0] or report["policy"])
    config = report.get("config") or {}
    spec = config.get("policy_spec") or {}
    ensemble = spec.get("ensemble_checkpoints") or []
    if ensemble:
        run = " + ".join([run] + [m["path"] for m in ensemble])
    # A policy file names its walking network in its spec; --checkpoint runs in the config.
    walking = (spec.get("walking_checkpoint") or {}).get("path") or config.get("walking_checkpoint")
    return f"{run}{WALKING_SUFFIX}{walking}" if walking else run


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
        half = _t95_half_width(means)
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


def _t95_half_width(values: Sequence[float]) -> float:
    """Half the width of the 95 % Student-t interval of the mean of ``values`` (>= 2 of them)."""
    return float(stats.t.ppf(0.975, len(values) - 1)) * statistics.stdev(values) / math.sqrt(len(values))


def _mean_rate(counts: Mapping[str, tuple[int, int]]) -> float:
    """A network's mean success: the unweighted mean over its behaviours' ``(successes, trials)``."""
    return statistics.fmean(s / n for s, n in counts.values())


def _interactive_counts(trials: Sequence[TrialResult]) -> dict[str, tuple[int, int]]:
    """{interactive behaviour: (successes, trials)} of one network."""
    counts: dict[str, list[int]] = {}
    for t in trials:
        if t.behaviour in INTERACTIVE:
            c = counts.setdefault(t.behaviour, [0, 0])
            c[0], c[1] = c[0] + int(t.success), c[1] + 1
    return {b: (s, n) for b, (s, n) in counts.items()}


def _measures(trial: TrialResult) -> dict[str, float]:
    """A trial's continuous measures (``xbg.sim.measures``) and, when it responded, its
    response time as ``response_time_s[<behaviour>]`` (behaviours respond at their own pace)."""
    if trial.response_time_s is None:
        return dict(trial.measures)
    return {**trial.measures, f"response_time_s[{trial.behaviour}]": trial.response_time_s}


def welch_interval(a: Sequence[float], b: Sequence[float], *, level: float = 0.95) -> dict[str, float]:
    """``mean(b) - mean(a)`` with its Welch t-interval: ``{"diff", "low", "high", "df"}``.
    Each sample needs at least 2 values; a zero spread in both gives a zero-width interval."""
    if len(a) < 2 or len(b) < 2:
        raise DataError(f"a network-level comparison needs at least 2 networks per group (4 recommended), got {len(a)} and {len(b)}")
    va, vb = statistics.variance(a) / len(a), statistics.variance(b) / len(b)
    diff = statistics.fmean(b) - statistics.fmean(a)
    if va + vb == 0:
        return {"diff": diff, "low": diff, "high": diff, "df": float("inf")}
    df = (va + vb) ** 2 / (va**2 / (len(a) - 1) + vb**2 / (len(b) - 1))
    half = float(stats.t.ppf(0.5 + level / 2, df)) * math.sqrt(va + vb)
    return {"diff": diff, "low": diff - half, "high": diff + half, "df": df}


def nested_bootstrap(a: Sequence[Mapping[str, tuple[int, int]]], b: Sequence[Mapping[str, tuple[int, int]]], *,
                     resamples: int = 10_000, seed: int = 0, level: float = 0.95) -> tuple[float, float]:
    """Percentile interval of the difference of group mean success, ``b - a``, resampling the
    networks of each group, then each network's trials within each behaviour (a resampled
    behaviour's successes are binomial at its observed rate). Networks are ``{behaviour:
    (successes, trials)}``; a network's mean is the unweighted mean over its behaviours."""
    rng = np.random.default_rng(seed)

    def group_means(group: Sequence[Mapping[str, tuple[int, int]]]) -> np.ndarray:
        behaviours = sorted(group[0])
        k = np.array([[net[x][0] for x in behaviours] for net in group], np.float64)  # (N, B)
        n = np.array([[net[x][1] for x in behaviours] for net in group], np.int64)
        pick = rng.integers(0, len(group), (resamples, len(group)))  # (R, N) networks drawn
        rates = rng.binomial(n[pick], (k / n)[pick]) / n[pick]  # (R, N, B) trials redrawn
        return rates.mean(axis=2).mean(axis=1)

    diffs = group_means(b) - group_means(a)
    tail = 100 * (1 - level) / 2
    return float(np.percentile(diffs, tail)), float(np.percentile(diffs, 100 - tail))


def compare_groups(a: Mapping[str, Sequence[TrialResult]], b: Mapping[str, Sequence[TrialResult]], *,
                   resamples: int = 10_000, seed: int = 0) -> dict[str, Any]:
    """Group ``b`` against group ``a``, each network one sample.

    Returns ``{"n": [N_a, N_b], "mean_rate": {"a", "b", "diff", "t95": [low, high], "df",
    "bootstrap95": [low, high], "resolved"}, "measures": {name: {"a", "b", "diff", "t95",
    "resolved"}}}``: the mean success over the interactive behaviours, then each continuous
    measure (``_measures``: ``xbg.sim.measures`` and the response time per behaviour) as a
    per-network mean over the trials that have it, for the measures every network has.
    ``resolved``: the 95 % interval(s) exclude zero.
    """
    counts = {side: [_interactive_counts(t) for t in group.values()] for side, group in (("a", a), ("b", b))}
    asked = {tuple(sorted(c)) for side in counts.values() for c in side}
    if len(asked) != 1 or not next(iter(asked)):
        raise DataError(f"the networks evaluated different interactive behaviours: {sorted(asked)}; compare like with like")
    means = {side: [_mean_rate(c) for c in nets] for side, nets in counts.items()}
    t = welch_interval(means["a"], means["b"])
    boot = nested_bootstrap(counts["a"], counts["b"], resamples=resamples, seed=seed)
    out: dict[str, Any] = {
        "n": [len(a), len(b)],
        "mean_rate": {"a": statistics.fmean(means["a"]), "b": statistics.fmean(means["b"]), "diff": t["diff"],
                      "t95": [t["low"], t["high"]], "df": t["df"], "bootstrap95": list(boot),
                      "resolved": bool(t["low"] > 0 or t["high"] < 0) and bool(boot[0] > 0 or boot[1] < 0)},
        "measures": {},
    }  # fmt: skip
    measured = {side: [[_measures(trial) for trial in trials] for trials in group.values()] for side, group in (("a", a), ("b", b))}
    names = set.intersection(*({m for trial in net for m in trial} for nets in measured.values() for net in nets))
    for name in sorted(names):
        per_net = {side: [statistics.fmean(trial[name] for trial in net if name in trial) for net in nets]
                   for side, nets in measured.items()}  # fmt: skip
        m = welch_interval(per_net["a"], per_net["b"])
        out["measures"][name] = {"a": statistics.fmean(per_net["a"]), "b": statistics.fmean(per_net["b"]), "diff": m["diff"],
                                 "t95": [m["low"], m["high"]], "resolved": bool(m["low"] > 0 or m["high"] < 0)}  # fmt: skip
    return out


def format_comparison(comparison: Mapping[str, Any]) -> str:
    """Plain text: the mean-success difference with both intervals, then each measure's."""
    na, nb = comparison["n"]
    r = comparison["mean_rate"]
    verdict = "resolved" if r["resolved"] else "not resolved (an interval includes 0)"
    lines = [f"against vs reports: {100 * r['diff']:+.1f} points of mean success ({100 * r['b']:.1f} vs {100 * r['a']:.1f} %, "
             f"{nb} vs {na} networks); Welch 95 % t-interval {100 * r['t95'][0]:+.1f} to {100 * r['t95'][1]:+.1f} "
             f"(df {r['df']:.1f}), nested bootstrap {100 * r['bootstrap95'][0]:+.1f} to {100 * r['bootstrap95'][1]:+.1f}: {verdict}"]  # fmt: skip
    for name, m in comparison["measures"].items():
        word = "resolved" if m["resolved"] else "not resolved"
        lines.append(f"  {name}: {m['b']:.4g} vs {m['a']:.4g}, difference {m['diff']:+.4g}, "
                     f"95 % t-interval {m['t95'][0]:+.4g} to {m['t95'][1]:+.4g}: {word}")  # fmt: skip
    return "\n".join(lines)


def ensemble_networks(run: str) -> tuple[list[str], str]:
    """The networks an ensemble's run name (``run_of``) averages, and the walking suffix they
    share (``""`` without one): ``"a + b + walking w"`` -> ``(["a", "b"], " + walking w")``."""
    networks, _, walking = run.partition(WALKING_SUFFIX)
    return networks.split(" + "), WALKING_SUFFIX + walking if walking else ""


def _trial_keys(trials: Sequence[TrialResult]) -> set[tuple[str, int]]:
    return {(t.behaviour, t.seed) for t in trials}


def compare_ensembles(networks: Mapping[str, Sequence[TrialResult]], ensembles: Mapping[str, Sequence[TrialResult]], *,
                      resamples: int = 10_000, seed: int = 0) -> dict[str, Any]:
    """Each ensemble against its own networks, each evaluated alone on the same trials: the
    gain of averaging, paired ensemble by ensemble (an ensemble and its networks share their
    training recipe, data and trials, so the pairing removes most of what separates ensembles).

    ``networks``: runs (``load_runs``) holding at least every network the ensembles name, each
    with the ensemble's walking network if it had one. Returns ``{"ensembles": [{"run",
    "mean_rate", "networks_mean_rate", "gain", "networks": [names]}], "n", "gain": {"mean",
    "t95": [low, high], "df", "bootstrap95": [low, high], "resolved"}, "behaviours": {b:
    {"ensembles": [successes, trials], "networks": [mean successes per ensemble's networks,
    summed, trials]}}, "shared": [networks in more than one ensemble]}``. ``t95`` is the paired
    t-interval of the mean gain over ensembles; the bootstrap resamples ensembles, then redraws
    every trial of an ensemble and of each of its networks; ``resolved``: both exclude zero.
    Ensembles that share networks are not independent samples and the intervals are then
    optimistic (``shared`` says which).
    """
    rows, pairs, used = [], [], {}
    for run, trials in ensembles.items():
        names, walking = ensemble_networks(run)
        if len(names) < 2:
            raise DataError(f"{run} is one network, not an ensemble")
        members = [name + walking for name in names]
        missing = [m for m in members if m not in networks]
        if missing:
            raise DataError(f"the ensemble {run} averages {', '.join(missing)}, evaluated alone in none of the reports "
                            f"given for its networks ({len(networks)} runs: {', '.join(networks) or 'none'})")  # fmt: skip
        for m in members:
            if _trial_keys(networks[m]) != _trial_keys(trials):
                raise DataError(f"{m} was evaluated on other trials than the ensemble {run}: compare on the same trials "
                                "(the same --trials, --seed-base and behaviours)")  # fmt: skip
            used.setdefault(m, []).append(run)
        counts = [_interactive_counts(trials)] + [_interactive_counts(networks[m]) for m in members]
        if not counts[0]:
            raise DataError(f"the ensemble {run} was evaluated on no interactive behaviour")
        means = [_mean_rate(c) for c in counts]
        pairs.append(counts)
        rows.append({"run": run, "mean_rate": means[0], "networks_mean_rate": statistics.fmean(means[1:]),
                     "gain": means[0] - statistics.fmean(means[1:]), "networks": members})  # fmt: skip
    if len({tuple(sorted(c[0])) for c in pairs}) != 1:
        raise DataError("the ensembles evaluated different interactive behaviours: compare like with like")
    gains = [row["gain"] for row in rows]
    n = len(gains)
    if n < 2:
        raise DataError(f"a paired comparison over ensembles needs at least 2 ensembles (4 recommended), got {n}")
    mean, half = statistics.fmean(gains), _t95_half_width(gains)
    boot = _paired_bootstrap(pairs, resamples=resamples, seed=seed)
    behaviours: dict[str, dict[str, list[float]]] = {}
    for counts in pairs:
        for b, (s, k) in counts[0].items():
            row = behaviours.setdefault(b, {"ensembles": [0, 0], "networks": [0.0, 0]})
            row["ensembles"][0] += s
            row["ensembles"][1] += k
            row["networks"][0] += statistics.fmean(c[b][0] for c in counts[1:])
            row["networks"][1] += k
    return {"ensembles": rows, "n": n,
            "gain": {"mean": mean, "t95": [mean - half, mean + half], "df": n - 1, "bootstrap95": list(boot),
                     "resolved": bool(mean - half > 0 or mean + half < 0) and bool(boot[0] > 0 or boot[1] < 0)},
            "behaviours": {b: behaviours[b] for b in BEHAVIOURS if b in behaviours},
            "shared": sorted(m for m, runs in used.items() if len(runs) > 1)}  # fmt: skip


def _paired_bootstrap(pairs: Sequence[Sequence[Mapping[str, tuple[int, int]]]], *, resamples: int, seed: int,
                      level: float = 0.95) -> tuple[float, float]:
    """Percentile interval of the mean gain: ensembles resampled with their own networks, then
    every network's (the ensemble's first) trials redrawn binomially per behaviour."""
    rng = np.random.default_rng(seed)
    gains = np.empty((resamples, len(pairs)))
    for j, counts in enumerate(pairs):
        behaviours = sorted(counts[0])
        k = np.array([[c[b][0] for b in behaviours] for c in counts], np.float64)  # (1 + M, B)
        n = np.array([[c[b][1] for b in behaviours] for c in counts], np.int64)
        rates = (rng.binomial(n, k / n, (resamples, *n.shape)) / n).mean(axis=2)  # (R, 1 + M)
        gains[:, j] = rates[:, 0] - rates[:, 1:].mean(axis=1)
    pick = rng.integers(0, len(pairs), (resamples, len(pairs)))
    means = np.take_along_axis(gains, pick, axis=1).mean(axis=1)
    tail = 100 * (1 - level) / 2
    return float(np.percentile(means, tail)), float(np.percentile(means, 100 - tail))


def format_ensembles(result: Mapping[str, Any]) -> str:
    """Plain text: one row per ensemble, the paired gain with both intervals, per behaviour."""
    lines = ["  ".join(["mean %".rjust(6), "its networks %".rjust(14), "gain".rjust(6), "ensemble"])]
    for row in result["ensembles"]:
        lines.append(f"{100 * row['mean_rate']:6.1f}  {100 * row['networks_mean_rate']:14.1f}  "
                     f"{100 * row['gain']:+6.1f}  {row['run']}")  # fmt: skip
    g = result["gain"]
    verdict = "resolved" if g["resolved"] else "not resolved (an interval includes 0)"
    ens = statistics.fmean(r["mean_rate"] for r in result["ensembles"])
    nets = statistics.fmean(r["networks_mean_rate"] for r in result["ensembles"])
    lines.append(f"over {result['n']} ensembles: {100 * g['mean']:+.1f} points of mean success against their own networks "
                 f"({100 * ens:.1f} vs {100 * nets:.1f} %); paired 95 % t-interval {100 * g['t95'][0]:+.1f} to "
                 f"{100 * g['t95'][1]:+.1f} (df {g['df']}), nested bootstrap {100 * g['bootstrap95'][0]:+.1f} to "
                 f"{100 * g['bootstrap95'][1]:+.1f}: {verdict}")  # fmt: skip
    per = ", ".join(f"{b} {v['ensembles'][0]}/{v['ensembles'][1]} vs {v['networks'][0]:.1f}/{v['networks'][1]}"
                    for b, v in result["behaviours"].items())  # fmt: skip
    lines.append(f"per behaviour, ensembles vs their networks (mean successes): {per}")
    if result["shared"]:
        lines.append(f"networks in more than one ensemble ({', '.join(result['shared'])}): the ensembles are not "
                     "independent samples and the intervals are optimistic")  # fmt: skip
    return "\n".join(lines)


def ablation_runs(groups: Mapping[str, Mapping[str, Sequence[TrialResult]]], *, resamples: int = 10_000) -> dict[str, Any]:
    """Table I at the network level: several networks per input variant.

    ``groups`` maps a variant (``rgb``, ``depth``, ``rgbd``) to its runs (``load_runs``),
    each a network evaluated alone (no walking network, which would carry another input) on
    the same number of trials per behaviour. Returns ``{"table": ablation_table of the rates
    pooled over each variant's networks, "variants": {variant: summarise_runs' "across"},
    "ordering": [{"higher", "lower", "strict", "comparison": compare_groups(lower,
    higher)["mean_rate"] or None, "verdict"}]}``. A pair's verdict is ``"as the paper"`` for a
    resolved positive difference (higher minus lower), ``"reversed"`` for a resolved negative
    one, else ``"not resolved"``; a pair with a variant of one network is not tested.
    ``strict`` is the paper's sign (RGB-D >= RGB allows a tie).
    """
    unknown = sorted(set(groups) - set(VARIANT_LABELS))
    if unknown or not groups:
        raise DataError(f"variants are {sorted(VARIANT_LABELS)}, got {sorted(groups)}")
    owner: dict[str, str] = {}
    for variant, runs in groups.items():
        for run in runs:
            if WALKING_SUFFIX in run:
                raise DataError(f"{run} ({variant}) was evaluated with a walking network: the ablation takes networks alone")
            if run in owner:
                raise DataError(f"{run} is in both the {owner[run]} and the {variant} group")
            owner[run] = variant
    summaries = {v: summarise_runs(runs) for v, runs in groups.items()}
    for variant, summary in summaries.items():
        if summary["across"]["mean"] is None:
            raise DataError(f"the {variant} reports hold no interactive behaviour: Table I has nothing to show for them")
    trials = {n for s in summaries.values() for row in s["runs"] for b, (_, n) in row["behaviours"].items() if b in INTERACTIVE}
    if len(trials) != 1:
        raise DataError(f"the networks were evaluated on {sorted(trials)} trials per behaviour: compare like with like")
    table = ablation_table({v: s["across"]["pooled"] for v, s in summaries.items()}, trials=trials.pop(),
                           networks={v: s["across"]["n_runs"] for v, s in summaries.items()})  # fmt: skip
    ordering = []
    for higher, lower, strict in PAPER_ORDERING:
        if higher not in groups or lower not in groups:
            continue
        pair: dict[str, Any] = {"higher": higher, "lower": lower, "strict": strict}
        if min(len(groups[higher]), len(groups[lower])) < 2:
            ordering.append({**pair, "comparison": None, "verdict": "not tested: a variant has one network"})
            continue
        m = compare_groups(groups[lower], groups[higher], resamples=resamples)["mean_rate"]
        verdict = ("as the paper" if m["diff"] > 0 else "reversed") if m["resolved"] else "not resolved"
        ordering.append({**pair, "comparison": m, "verdict": verdict})
    return {"table": table, "variants": {v: s["across"] for v, s in summaries.items()}, "ordering": ordering}


def format_ablation_runs(result: Mapping[str, Any]) -> str:
    """Plain text: Table I with the measured rows, each variant's network-level mean and
    interval, then each pair of the paper's ordering with its verdict."""
    lines = [format_table(result["table"]), ""]
    for variant, a in result["variants"].items():
        spread = (f", SD {100 * a['sd']:.1f} points, 95 % t-interval {100 * a['t95'][0]:.1f}-{100 * a['t95'][1]:.1f} %"
                  if a["sd"] is not None else " (one network: no spread)")  # fmt: skip
        lines.append(f"{VARIANT_LABELS[variant]}: mean {100 * a['mean']:.1f} % over {a['n_runs']} networks{spread}")
    for pair in result["ordering"]:
        m = pair["comparison"]
        claim = f"{VARIANT_LABELS[pair['higher']]} {'>' if pair['strict'] else '>='} {VARIANT_LABELS[pair['lower']]}"
        figures = ("" if m is None else
                   f" {100 * m['diff']:+.1f} points, Welch {100 * m['t95'][0]:+.1f} to {100 * m['t95'][1]:+.1f}, "
                   f"bootstrap {100 * m['bootstrap95'][0]:+.1f} to {100 * m['bootstrap95'][1]:+.1f}:")  # fmt: skip
        lines.append(f"{claim}:{figures} {pair['verdict']}")
    return "\n".join(lines)


__all__ = ["ablation_runs", "compare_ensembles", "compare_groups", "ensemble_networks", "format_ablation_runs", "format_comparison",
           "format_ensembles", "format_runs", "load_runs", "nested_bootstrap", "report_files", "run_of",
           "summarise_runs", "welch_interval"]
