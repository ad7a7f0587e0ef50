"""What ``xbg inspect`` shows: episodes, durations, labels, sync reports, signal ranges."""

from __future__ import annotations

from typing import Any

import numpy as np

from xbg.dataset.reader import Dataset, Episode
from xbg.spec.behaviours import behaviour_name

RANGE_FIELDS = ("joint_pos_rad", "motor_current", "walk_goal")


def episode_summary(ep: Episode) -> dict[str, Any]:
    labels, counts = np.unique(ep.load("behaviour_id"), return_counts=True)
    ranges = {}
    for name in RANGE_FIELDS:
        x = ep.load(name).astype(np.float64)
        ranges[name] = {"min": x.min(axis=0).round(4).tolist(), "max": x.max(axis=0).round(4).tolist()}
    depth_mid = np.asarray(ep["depth_mm"][ep.n_frames // 2])
    return {
        "episode_id": ep.episode_id,
        "n_frames": ep.n_frames,
        "duration_s": round(float(ep.meta.get("duration_s", 0.0)), 3),
        "behaviour": ep.meta.get("behaviour", "unknown"),
        "frame_labels": {behaviour_name(int(k)): int(c) for k, c in zip(labels, counts, strict=True)},
        "segments": int(ep.load("segment").max()) + 1,
        "source": ep.meta.get("source", {}),
        "sync_report": ep.meta.get("sync_report"),
        "ranges": ranges,
        "depth_mm_middle_frame": {"min": int(depth_mid.min()), "max": int(depth_mid.max()),
                                   "no_data_fraction": round(float((depth_mid == 0).mean()), 4)},
    }  # fmt: skip


def dataset_summary(ds: Dataset) -> dict[str, Any]:
    episodes = [episode_summary(ep) for ep in ds.episodes]
    by_behaviour: dict[str, dict[str, float]] = {}
    for e in episodes:
        b = by_behaviour.setdefault(str(e["behaviour"]), {"episodes": 0, "duration_s": 0.0})
        b["episodes"] += 1
        b["duration_s"] = round(b["duration_s"] + float(e["duration_s"]), 3)
    return {
        "root": str(ds.root),
        "schema_version": ds.header["schema_version"],
        "robot": ds.header["robot"],
        "image_size": ds.image_size,
        "n_episodes": len(episodes),
        "n_frames": sum(int(e["n_frames"]) for e in episodes),
        "duration_s": round(sum(float(e["duration_s"]) for e in episodes), 3),
        "behaviours": by_behaviour,
        "unfinished_writes": [p.name for p in ds.unfinished()],
        "fields": ds.header["fields"],
        "episodes": episodes,
    }


def format_summary(s: dict[str, Any]) -> str:
    """Human-readable text of ``dataset_summary``."""
    lines = [
        f"dataset {s['root']}  (schema v{s['schema_version']}, robot {s['robot']}, {s['image_size']}px)",
        f"{s['n_episodes']} episodes, {s['n_frames']} frames, {s['duration_s']:.1f} s",
    ]
    for name, b in sorted(s["behaviours"].items()):
        lines.append(f"  {name:<20} {b['episodes']:>4} episodes {b['duration_s']:>9.1f} s")
    if s["unfinished_writes"]:
        lines.append(f"unfinished writes (ignored): {', '.join(s['unfinished_writes'])}")
    lines.append("")
    lines.append(f"{'episode':<48} {'frames':>6} {'dur s':>7} {'rate Hz':>7} {'skew ms':>13} {'gaps':>4} {'drop':>4}  behaviour")
    for e in s["episodes"]:
        r = e["sync_report"] or {}
        skew = r.get("state_skew_ms", {})
        skew_txt = f"{skew.get('mean', 0):.1f}/{skew.get('max', 0):.1f}" if skew else "-"
        dropped = r.get("frames_dropped", 0)
        # An episode without a sync report (simulated, recorded by xbg run) was written at its own
        # frame rate: its rate is its frames over its duration, not 0.
        rate_hz = r.get("camera_rate_hz") or ((e["n_frames"] - 1) / e["duration_s"] if e["duration_s"] > 0 else 0.0)
        lines.append(
            f"{e['episode_id'][:48]:<48} {e['n_frames']:>6} {e['duration_s']:>7.1f} "
            f"{rate_hz:>7.2f} {skew_txt:>13} {len(r.get('camera_gaps', [])):>4} "
            f"{dropped:>4}  {e['behaviour']}"
        )
    if s["episodes"]:
        e = s["episodes"][0]
        lines.append("")
        lines.append(f"signal ranges of {e['episode_id']}:")
        for name, rng in e["ranges"].items():
            lines.append(f"  {name:<14} min {min(rng['min']):+.3f}  max {max(rng['max']):+.3f}")
    return "\n".join(lines)
