"""Closed loop beside the recording: where a policy's own rollout leaves its demonstration.

A simulated demonstration records its scene (behaviour, seed, appearance), so the same scene
can be replayed with the policy in the loop. Until the policy acts differently, the robot,
the images and the person match the recording frame for frame; the first frames where they
part show what the policy got wrong and what it then saw that training never showed it
(the train/deploy mismatches of the simulated operator were found this way).

Per 30 Hz tick the trace keeps the measured joints, the recorded joints, the runner's
proposal (before the safety gate), the walking goal sent and recorded, and the mean absolute
difference of the rendered RGB (grey levels) and depth (mm) to the recorded frames.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from xbg.evaluate.rollout import drive, n_steps
from xbg.runtime.gate_config import GateConfig
from xbg.runtime.loop import Tick
from xbg.spec.control import Policy
from xbg.spec.errors import DataError
from xbg.spec.limits import WALK_DEADBAND
from xbg.spec.robot import RobotSpec


@dataclass(frozen=True, kw_only=True)
class Trace:
    """One replayed episode. Shapes: T ticks, J joints, W = 3 walking values.

    ``proposal`` is NaN where the runner held (warm-up) or the gate faulted.
    """

    episode_id: str
    time_s: np.ndarray  # (T,)
    measured_rad: np.ndarray  # (T, J)
    recorded_rad: np.ndarray  # (T, J)
    proposal: np.ndarray  # (T, J + W) physical units
    walk_sent: np.ndarray  # (T, W)
    walk_recorded: np.ndarray  # (T, W)
    rgb_diff: np.ndarray  # (T,) mean |rendered - recorded|, grey levels
    depth_diff_mm: np.ndarray  # (T,)
    outcome: str
    interventions: dict[str, int]


def replay(policy: Policy, sim: Any, episode: Any, *, gate: GateConfig) -> Trace:
    """Run ``policy`` closed loop on ``episode``'s scene in ``sim`` (a ``SimAdapter``), through
    the same loop and ``gate`` as a trial, beside the recording."""
    meta = episode.meta
    missing = [k for k in ("behaviour", "seed", "appearance") if k not in meta]
    if missing:
        raise DataError(f"episode {episode.episode_id} has no {missing} in its metadata: only simulated "
                        "demonstrations (xbg sim generate) can be replayed", source=str(episode.path))
    scene = sim.scene(meta["behaviour"], int(meta["seed"]), meta["appearance"])
    recorded = episode.load("joint_pos_rad")
    walk_recorded = episode.load("walk_goal")
    rgb, depth = episode["rgb"], episode["depth_mm"]
    n = min(len(recorded), n_steps(sim, scene))
    rows: dict[str, list[Any]] = {k: [] for k in ("time", "measured", "proposal", "sent", "rgb", "depth")}
    no_proposal = np.full(sim.spec.target_dim, np.nan)

    def observe(tick: Tick) -> None:
        k, obs = tick.index, tick.obs
        if k >= n or obs is None:
            return
        rows["time"].append(obs.frame_time_s)
        rows["measured"].append(np.asarray(obs.joint_pos_rad, np.float64))
        rows["proposal"].append(no_proposal if tick.proposal is None else np.asarray(tick.proposal, np.float64))
        rows["sent"].append(np.zeros(sim.spec.n_walk) if tick.command is None else tick.command.walk_goal)
        rows["rgb"].append(np.abs(obs.rgb.astype(np.int16) - np.asarray(rgb[k]).astype(np.int16)).mean())
        rows["depth"].append(np.abs(obs.depth_mm.astype(np.float64) - np.asarray(depth[k], np.float64)).mean())

    report = drive(sim, policy, scene, gate=gate, on_tick=observe, ticks=n + 1)
    return Trace(
        episode_id=episode.episode_id, time_s=np.asarray(rows["time"]), measured_rad=np.stack(rows["measured"]),
        recorded_rad=np.asarray(recorded[:n], np.float64), proposal=np.stack(rows["proposal"]),
        walk_sent=np.stack(rows["sent"]), walk_recorded=np.asarray(walk_recorded[:n], np.float64),
        rgb_diff=np.asarray(rows["rgb"]), depth_diff_mm=np.asarray(rows["depth"]),
        outcome=sim.score().reason, interventions=dict(report.counters),
    )  # fmt: skip


def first_time(trace: Trace, mask: np.ndarray) -> float | None:
    """Time of the first tick where ``mask`` (T,) holds, or None."""
    hits = np.flatnonzero(mask)
    return float(trace.time_s[hits[0]]) if hits.size else None


def summarise(trace: Trace, spec: RobotSpec, *, joint_tol_rad: float = 0.1, rgb_tol: float = 10.0) -> dict[str, Any]:
    """When each joint first left its recording by more than ``joint_tol_rad``, its largest
    gap, and when the head camera's view first differed by more than ``rgb_tol`` grey levels."""
    gap = np.abs(trace.measured_rad - trace.recorded_rad)
    joints = {}
    for j, name in enumerate(spec.joint_names):
        t = first_time(trace, gap[:, j] > joint_tol_rad)
        if t is not None:
            joints[name] = {"first_apart_s": round(t, 3), "max_gap_rad": round(float(gap[:, j].max()), 3)}
    walk_gap = np.abs(trace.walk_sent - trace.walk_recorded).max(axis=1)
    return {
        "episode": trace.episode_id,
        "outcome": trace.outcome,
        "interventions": trace.interventions,
        "joints_apart": dict(sorted(joints.items(), key=lambda kv: kv[1]["first_apart_s"])),
        "walk_apart_s": first_time(trace, walk_gap > WALK_DEADBAND),
        "view_apart_s": first_time(trace, trace.rgb_diff > rgb_tol),
        "tolerances": {"joint_rad": joint_tol_rad, "rgb_grey": rgb_tol, "walk": WALK_DEADBAND},
    }


def trace_table(trace: Trace, spec: RobotSpec) -> tuple[list[str], np.ndarray]:
    """CSV header and (T, columns) rows: time, image gaps, then per joint measured / recorded
    / proposal, then per walking value sent / recorded / proposal."""
    header = ["time_s", "rgb_diff", "depth_diff_mm"]
    cols = [trace.time_s[:, None], trace.rgb_diff[:, None], trace.depth_diff_mm[:, None]]
    for j, name in enumerate(spec.joint_names):
        header += [f"measured/{name}", f"recorded/{name}", f"proposal/{name}"]
        cols += [trace.measured_rad[:, j : j + 1], trace.recorded_rad[:, j : j + 1], trace.proposal[:, j : j + 1]]
    for w, name in enumerate(spec.walk_names):
        header += [f"walk_sent/{name}", f"walk_recorded/{name}", f"proposal/walk/{name}"]
        p = trace.proposal[:, spec.n_joints + w : spec.n_joints + w + 1]
        cols += [trace.walk_sent[:, w : w + 1], trace.walk_recorded[:, w : w + 1], p]
    return header, np.concatenate(cols, axis=1)


def write_trace(trace: Trace, spec: RobotSpec, out_dir: Path) -> Path:
    """``trace_<episode>.csv`` in ``out_dir`` (written atomically)."""
    from xbg.dataset.atomic import write_bytes_atomic

    header, table = trace_table(trace, spec)
    lines = [",".join(header)] + [",".join(f"{v:.5g}" for v in row) for row in table]
    path = Path(out_dir) / f"trace_{trace.episode_id}.csv"
    write_bytes_atomic(path, ("\n".join(lines) + "\n").encode())
    return path
