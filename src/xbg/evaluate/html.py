"""Self-contained offline HTML page of an evaluation report.

Everything is inline: the success-rate plot is SVG drawn here, head-camera frame strips are
base64 PNG. No script, no stylesheet or font is fetched, so the page reads offline.
"""

from __future__ import annotations

import base64
import html
import io
import json
from collections.abc import Sequence
from typing import Any

import numpy as np
from PIL import Image

from xbg.evaluate.belief import trace_arrays
from xbg.evaluate.trial import TrialResult
from xbg.spec.behaviours import BEHAVIOURS

_STYLE = """
body{font-family:sans-serif;margin:2em;max-width:70em;color:#222}
table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;padding:.25em .6em;text-align:left}
th{background:#eee}.ok{color:#176b2c}.bad{color:#a11}pre{background:#f6f6f6;padding:1em;overflow:auto}
img.strip{image-rendering:pixelated;border:1px solid #999;max-width:100%}
"""


def _e(value: object) -> str:
    return html.escape(str(value))


def _pct(value: float | None) -> str:
    return "n/a" if value is None else f"{100 * value:.0f} %"


def rate_plot_svg(behaviours: dict[str, dict[str, Any]], *, width_px: int = 640, bar_h_px: int = 26) -> str:
    """Horizontal bars of success rate with the 95 % Wilson interval as a whisker."""
    label_w, pad = 150, 10
    plot_w = width_px - label_w - 2 * pad
    height = bar_h_px * len(behaviours) + 40
    parts = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{width_px}" height="{height}" role="img">']
    for tick in (0.0, 0.25, 0.5, 0.75, 1.0):
        x = label_w + tick * plot_w
        parts.append(f'<line x1="{x:.1f}" y1="0" x2="{x:.1f}" y2="{height - 20}" stroke="#ddd"/>')
        parts.append(f'<text x="{x:.1f}" y="{height - 5}" font-size="11" text-anchor="middle">{tick:.0%}</text>')
    for i, (name, b) in enumerate(behaviours.items()):
        y = 5 + i * bar_h_px
        rate = b["rate"] or 0.0
        lo, hi = b["wilson95"]
        parts.append(f'<text x="{label_w - 6}" y="{y + bar_h_px * 0.6:.1f}" font-size="12" text-anchor="end">{_e(name)}</text>')
        parts.append(f'<rect x="{label_w}" y="{y + 3}" width="{rate * plot_w:.1f}" height="{bar_h_px - 8}" fill="#4a7fb5"/>')
        mid = y + bar_h_px / 2 - 1
        parts.append(
            f'<line x1="{label_w + lo * plot_w:.1f}" y1="{mid:.1f}" x2="{label_w + hi * plot_w:.1f}" y2="{mid:.1f}" '
            'stroke="#222" stroke-width="2"/>'
        )
        for edge in (lo, hi):
            x = label_w + edge * plot_w
            parts.append(f'<line x1="{x:.1f}" y1="{mid - 5:.1f}" x2="{x:.1f}" y2="{mid + 5:.1f}" stroke="#222" stroke-width="2"/>')
        parts.append(f'<text x="{label_w + plot_w + 4}" y="{y + bar_h_px * 0.6:.1f}" font-size="11">{b["successes"]}/{b["trials"]}</text>')
    parts.append("</svg>")
    return "".join(parts)


_BELIEF_COLOURS = ("#d62728", "#ff7f0e", "#2ca02c", "#1f77b4", "#9467bd", "#7f7f7f", "#8c564b")
"""One colour per ``BEHAVIOURS`` entry, in order."""


def belief_plot_svg(belief: dict[str, Any], *, width_px: int = 640, height_px: int = 110) -> str:
    """The behaviour head's probabilities over a trial: one line per behaviour, a dashed line
    at the cue (``read_from_s``), a legend."""
    times, p = trace_arrays(belief)
    left, legend_h, bottom = 30, 16, 14
    plot_w, plot_h = width_px - left - 5, height_px - legend_h - bottom
    span = max(float(times[-1] - times[0]), 1e-6)

    def x(t: float) -> float:
        return left + (t - float(times[0])) / span * plot_w

    def y(v: float) -> float:
        return legend_h + (1.0 - v) * plot_h

    parts = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{width_px}" height="{height_px}" role="img">',
             f'<rect x="{left}" y="{legend_h}" width="{plot_w}" height="{plot_h}" fill="none" stroke="#bbb"/>',
             f'<text x="{left - 4}" y="{legend_h + 9}" font-size="10" text-anchor="end">1</text>',
             f'<text x="{left - 4}" y="{legend_h + plot_h}" font-size="10" text-anchor="end">0</text>']  # fmt: skip
    for i, (name, colour) in enumerate(zip(BEHAVIOURS, _BELIEF_COLOURS, strict=True)):
        points = " ".join(f"{x(t):.1f},{y(v):.1f}" for t, v in zip(times, p[:, i], strict=True))
        parts.append(f'<polyline points="{points}" fill="none" stroke="{colour}" stroke-width="1.3"/>')
        parts.append(f'<text x="{left + i * 88}" y="11" font-size="10" fill="{colour}">{_e(name)}</text>')
    cue = float(belief["read_from_s"])
    if times[0] <= cue <= times[-1]:
        parts.append(f'<line x1="{x(cue):.1f}" y1="{legend_h}" x2="{x(cue):.1f}" y2="{legend_h + plot_h}" '
                     'stroke="#222" stroke-dasharray="3,3"/>')  # fmt: skip
    parts.append(f'<text x="{left}" y="{height_px - 2}" font-size="10">{times[0]:.1f} s</text>')
    parts.append(f'<text x="{left + plot_w}" y="{height_px - 2}" font-size="10" text-anchor="end">{times[-1]:.1f} s</text>')
    parts.append("</svg>")
    return "".join(parts)


def frame_strip_png(frames: Sequence[np.ndarray]) -> str:
    """Frames u8 (h, w, 3) side by side as a ``data:image/png;base64,...`` URI."""
    tiles = [np.asarray(f, np.uint8) for f in frames]
    h = min(t.shape[0] for t in tiles)
    strip = np.concatenate([t[:h] for t in tiles], axis=1)
    buf = io.BytesIO()
    Image.fromarray(strip).save(buf, format="PNG")
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


def _behaviour_table(behaviours: dict[str, dict[str, Any]]) -> str:
    rows = ["<tr><th>behaviour</th><th>successes / trials</th><th>rate</th><th>Wilson 95 %</th>"
            "<th>response time median (s)</th><th>failures</th></tr>"]  # fmt: skip
    for name, b in behaviours.items():
        lo, hi = b["wilson95"]
        median = b["response_time_s"]["median"]
        fails = ", ".join(f"{_e(k)}: {v}" for k, v in b["failures"].items()) or "-"
        rows.append(
            f"<tr><td>{_e(name)}</td><td>{b['successes']} / {b['trials']}</td><td>{_pct(b['rate'])}</td>"
            f"<td>[{_pct(lo)}, {_pct(hi)}]</td><td>{'-' if median is None else f'{median:.2f}'}</td><td>{fails}</td></tr>"
        )
    return "<table>" + "".join(rows) + "</table>"


def _strips(trials: Sequence[TrialResult]) -> str:
    """One success and one failure per behaviour, where frames were recorded."""
    chosen: dict[tuple[str, bool], TrialResult] = {}
    for t in trials:
        if t.frames and (t.behaviour, t.success) not in chosen:
            chosen[(t.behaviour, t.success)] = t
    if not chosen:
        return "<p>No head-camera frames were recorded.</p>"
    out = []
    for (behaviour, success), t in sorted(chosen.items(), key=lambda kv: (kv[0][0], not kv[0][1])):
        css = "ok" if success else "bad"
        out.append(
            f'<h3>{_e(behaviour)}: <span class="{css}">{_e(t.reason)}</span> (seed {t.seed})</h3>'
            f'<img class="strip" alt="head camera, {_e(behaviour)} seed {t.seed}" src="{frame_strip_png(t.frames)}"/>'
        )
        if t.belief is not None:
            out.append(f"<p>What the network read (dashed: the cue):</p>{belief_plot_svg(t.belief)}")
    return "".join(out)


def _read_as(t: TrialResult) -> str:
    if t.belief is None:
        return "-"
    read = t.belief["read_as"]
    return f"{_e(read)} ({t.belief['mean'][read]:.2f})"


def _trial_rows(trials: Sequence[TrialResult], recordings: dict[str, str]) -> str:
    """One row per trial; ``recordings``: {trial index: its Rerun recording's file name}."""
    rows = ["<tr><th>#</th><th>behaviour</th><th>seed</th><th>result</th><th>response (s)</th><th>duration (s)</th>"
            "<th>policy</th><th>read as (mean p)</th><th>why it failed</th><th>recording</th></tr>"]  # fmt: skip
    for i, t in enumerate(trials):
        css = "ok" if t.success else "bad"
        rt = "-" if t.response_time_s is None else f"{t.response_time_s:.2f}"
        name = recordings.get(str(i))
        link = "-" if name is None else f'<a href="{_e(name)}">{_e(name)}</a>'
        rows.append(
            f'<tr><td>{i}</td><td>{_e(t.behaviour)}</td><td>{t.seed}</td><td class="{css}">{_e(t.reason)}</td>'
            f"<td>{rt}</td><td>{t.duration_s:.1f}</td><td>{_e(t.policy)}</td><td>{_read_as(t)}</td><td>{_e(t.detail)}</td>"
            f"<td>{link}</td></tr>"
        )
    return "<table>" + "".join(rows) + "</table>"


def _read_as_table(read_as: dict[str, dict[str, int]]) -> str:
    """Rows: scene type; columns: the behaviour its trials were read as."""
    columns = [b for b in BEHAVIOURS if any(b in row for row in read_as.values())]
    rows = ["<tr><th>scene</th>" + "".join(f"<th>{_e(c)}</th>" for c in columns) + "</tr>"]
    for scene, row in read_as.items():
        rows.append(f"<tr><td>{_e(scene)}</td>" + "".join(f"<td>{row.get(c, 0)}</td>" for c in columns) + "</tr>")
    return "<table>" + "".join(rows) + "</table>"


def _ablation_table(ablation: dict[str, Any]) -> str:
    """Rows: variant (measured or paper); columns: behaviours."""
    columns: list[str] = ablation["behaviours"]
    rows = ["<tr><th>model</th>" + "".join(f"<th>{_e(c)}</th>" for c in columns) + "</tr>"]
    for row in ablation["rows"]:
        cells = "".join(f"<td>{_pct(row['rates'].get(c))}</td>" for c in columns)
        rows.append(f"<tr><td>{_e(row['label'])}</td>{cells}</tr>")
    return "<table>" + "".join(rows) + "</table>"


def _blending_rows(sequence: Sequence[dict[str, Any]]) -> str:
    head = ("<tr><th>#</th><th>behaviour</th><th>outcome</th><th>cue (s)</th>"
            "<th>arms from rest at cue (rad)</th><th>walking (% of segment)</th><th>why it failed</th></tr>")  # fmt: skip
    rows = [
        f"<tr><td>{i}</td><td>{_e(s['behaviour'])}</td><td>{_e(s['reason'])}</td><td>{s['cue_s']:.1f}</td>"
        f"<td>{s['arms_from_rest_rad']:.2f}</td><td>{_pct(s['walking_fraction'])}</td><td>{_e(s['detail'])}</td></tr>"
        for i, s in enumerate(sequence)
    ]
    return "<table>" + head + "".join(rows) + "</table>"


def render_html(report: dict[str, Any], trials: Sequence[TrialResult]) -> str:
    """The whole page as one string."""
    ft = report["false_trigger_rate"]
    blending = report.get("blending")
    sections = [
        f"<h1>XBG closed-loop evaluation: {_e(report['policy'])}</h1>",
        f"<p>{_e(report['code_version'])} · {_e(report['created_utc'])} · "
        f"checkpoints: {_e(', '.join(report['checkpoints']) or 'none (scripted policy)')}</p>",
        f"<p>Mean success over interactive behaviours: <b>{_pct(report['mean_rate'])}</b>. "
        f"False triggers on idle/passer-by scenes: <b>{ft['false_triggers']}/{ft['trials']}</b> ({_pct(ft['rate'])}).</p>",
        "<h2>Success rate per behaviour (bars) with 95 % Wilson interval (whiskers)</h2>",
        rate_plot_svg(report["behaviours"]) if report["behaviours"] else "<p>No trials.</p>",
        _behaviour_table(report["behaviours"]),
    ]
    if blending:
        sections += [
            f"<h2>Behaviour blending</h2><p>{blending['completed']} of {blending['total']} chained interactions "
            f"completed ({_pct(blending['fraction'])}), Wilson 95 % [{_pct(blending['wilson95'][0])}, "
            f"{_pct(blending['wilson95'][1])}].</p>",
            _blending_rows(blending["sequence"]),
        ]
    if report.get("ablation"):
        sections += ["<h2>Ablation (the paper's Table I layout)</h2>", _ablation_table(report["ablation"])]
    if report.get("read_as"):
        sections += [
            "<h2>What the network read</h2><p>Trials per scene type by the behaviour the network's "
            "behaviour head read most (mean probability over the frames from the scene's cue on).</p>",
            _read_as_table(report["read_as"]),
        ]
    if report.get("selection"):
        sections += ["<h2>Checkpoint selection</h2>", f"<pre>{_e(json.dumps(report['selection'], indent=2))}</pre>"]
    sections += [
        "<h2>Head camera: one success and one failure per behaviour</h2>",
        _strips(trials),
        "<h2>Trials</h2>",
        "<p>Any trial runs again into a Rerun recording (camera, joints measured, proposed and sent, walking goal, "
        "gate, the behaviour head, the scene): <code>xbg view eval_report.json --trial N</code>, N from the # "
        "column; <code>xbg eval --record-failures</code> writes those of the failed trials, linked below.</p>",
        _trial_rows(trials, report.get("recordings") or {}),
        "<h2>Configuration</h2>",
        f"<pre>{_e(json.dumps(report['config'], indent=2, default=str))}</pre>",
    ]
    return (
        '<!DOCTYPE html><html lang="en"><head><meta charset="utf-8"><title>XBG evaluation</title>'
        f"<style>{_STYLE}</style></head><body>{''.join(sections)}</body></html>\n"
    )
