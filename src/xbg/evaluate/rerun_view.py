"""Rerun recordings (``.rrd``) of an episode or of an evaluation trial, on one timeline.

A recording has one timeline, ``time`` (seconds from the first frame), and these entities:

    camera/rgb                       head camera, u8 RGB as the policy saw it
    camera/depth                     aligned depth, u16 mm (``meter`` = 1000)
    joints/<joint>/measured          rad, per 30 Hz frame
    walk/<value>/goal                episodes: the walking goal recorded (in [-1, 1])
    currents/<joint>                 episodes: the low-passed arm currents
    events                           text: behaviour labels and segments (episodes); the cue,
                                     the response, the outcome and gate mode changes (trials)
  trials and recorded ``xbg run`` sessions:
    joints/<joint>/proposed          the policy's proposal before the gate (none while it holds)
    joints/<joint>/sent              what the gate sent
    walk/<value>/proposed, /sent     the walking goal, likewise
    gate/mode                        0 DISARMED, 1 HOLD, 2 ACTIVE
  trials only:
    gate/intervention/<protection>   1 on the frames where that protection acted
    belief/<behaviour>               the behaviour head's probabilities
    world/robot, world/human, world/box, world/robot_palm, world/human_palm
                                     simulator positions [m], x y on the floor, z up

A trial is not stored by ``xbg eval``: it is run again from its seed, with the policy and the
gate of its report, through the same loop (``rollout.drive``); the outcome of the run is
written beside the one the report holds, so a replay that did not reproduce says so.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np

from xbg.evaluate.rollout import drive
from xbg.runtime.gate import ACTIVE, DISARMED
from xbg.runtime.gate_config import GateConfig
from xbg.runtime.loop import Tick
from xbg.runtime.recorder import GATE_MODE_CODES as MODE_CODES
from xbg.spec.behaviours import BEHAVIOURS
from xbg.spec.control import Policy
from xbg.spec.robot import RobotSpec

if TYPE_CHECKING:
    import rerun as rr

    from xbg.dataset.reader import Episode
    from xbg.evaluate.sim_adapter import SimAdapter, TrialOutcome

TIMELINE = "time"
APPLICATION_ID = "xbg"

T = TypeVar("T")


def write_rrd(path: Path, recording_id: str, fill: Callable[[rr.RecordingStream], T]) -> T:
    """Write the recording ``fill`` logs into ``path`` atomically (a temp file renamed in place
    once the stream is flushed); returns what ``fill`` returns."""
    import rerun as rr

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    rec = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id)
    try:
        rec.save(tmp)
        result = fill(rec)
        rec.flush()
        rec.disconnect()
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return result


def log_series(rec: rr.RecordingStream, entity: str, time_s: np.ndarray, values: np.ndarray) -> None:
    """One scalar series: ``values`` (T,) at ``time_s`` (T,); NaN frames are left out."""
    import rerun as rr

    values = np.asarray(values, np.float64)
    keep = np.isfinite(values)
    if keep.any():
        rr.send_columns(entity, indexes=[rr.TimeColumn(TIMELINE, duration=np.asarray(time_s, np.float64)[keep])],
                        columns=rr.Scalars.columns(scalars=values[keep]), recording=rec)  # fmt: skip


def log_frames(rec: rr.RecordingStream, time_s: np.ndarray, rgb: Iterable[np.ndarray],
               depth_mm: Iterable[np.ndarray]) -> None:  # fmt: skip
    """Head-camera images: ``rgb`` u8 (H, W, 3) and ``depth_mm`` u16 (H, W), one per ``time_s``."""
    import rerun as rr

    for t, image, depth in zip(time_s, rgb, depth_mm, strict=True):
        rec.set_time(TIMELINE, duration=float(t))
        rec.log("camera/rgb", rr.Image(np.asarray(image, np.uint8)))
        rec.log("camera/depth", rr.DepthImage(np.asarray(depth, np.uint16), meter=1000.0))


def log_event(rec: rr.RecordingStream, time_s: float, text: str, *, level: str = "INFO") -> None:
    import rerun as rr

    rec.set_time(TIMELINE, duration=float(time_s))
    rec.log("events", rr.TextLog(text, level=level))


def log_episode(rec: rr.RecordingStream, episode: Episode, spec: RobotSpec) -> int:
    """An episode of a dataset (a demonstration, an ingested robot log or an ``xbg run
    --record`` session): its frames, joints, currents, walking goal, behaviour labels and
    segments. Returns the number of frames."""
    from xbg.spec.behaviours import behaviour_name

    stamps = episode.load("timestamp_s").astype(np.float64)
    time_s = stamps - stamps[0] if len(stamps) else stamps
    log_frames(rec, time_s, episode["rgb"], episode["depth_mm"])
    joints, currents, walk = episode.load("joint_pos_rad"), episode.load("motor_current"), episode.load("walk_goal")
    for j, name in enumerate(spec.joint_names):
        log_series(rec, f"joints/{name}/measured", time_s, joints[:, j])
    for j, name in enumerate(spec.current_joints):
        log_series(rec, f"currents/{name}", time_s, currents[:, j])
    for w, name in enumerate(spec.walk_names):
        log_series(rec, f"walk/{name}/goal", time_s, walk[:, w])
    if "proposal" in episode.fields():  # an ``xbg run --record`` session: what each tick proposed and sent
        log_commands(rec, spec, time_s, proposal=np.where(episode.load("proposed")[:, None], episode.load("proposal"), np.nan),
                     sent_rad=episode.load("sent_joint_ref_rad"), walk_sent=episode.load("sent_walk_goal"),
                     mode=episode.load("gate_mode"))  # fmt: skip
    log_event(rec, 0.0, f"episode {episode.episode_id}: {episode.meta.get('source', 'unknown source')}, "
                        f"behaviour {episode.meta.get('behaviour', 'unknown')}")  # fmt: skip
    labels, segments = episode.load("behaviour_id"), episode.load("segment")
    for k in range(len(time_s)):
        if k == 0 or labels[k] != labels[k - 1]:
            log_event(rec, time_s[k], f"label: {behaviour_name(int(labels[k]))}")
        if k > 0 and segments[k] != segments[k - 1]:
            log_event(rec, time_s[k], f"segment {int(segments[k])} starts (a gap in the recording)", level="WARN")
    return len(time_s)


def log_commands(rec: rr.RecordingStream, spec: RobotSpec, time_s: np.ndarray, *, proposal: np.ndarray,
                 sent_rad: np.ndarray, walk_sent: np.ndarray, mode: np.ndarray) -> None:  # fmt: skip
    """What each tick proposed ((T, J + W), NaN where nothing) and sent ((T, J), (T, W)), and
    the gate's mode ((T,) ``MODE_CODES``)."""
    for j, name in enumerate(spec.joint_names):
        log_series(rec, f"joints/{name}/proposed", time_s, proposal[:, j])
        log_series(rec, f"joints/{name}/sent", time_s, sent_rad[:, j])
    for w, name in enumerate(spec.walk_names):
        log_series(rec, f"walk/{name}/proposed", time_s, proposal[:, spec.n_joints + w])
        log_series(rec, f"walk/{name}/sent", time_s, walk_sent[:, w])
    log_series(rec, "gate/mode", time_s, mode)


@dataclass(frozen=True, kw_only=True)
class TrialRecord:
    """Per 30 Hz tick of a trial (T ticks with an observation; J joints, W walking values)."""

    time_s: np.ndarray  # (T,)
    measured_rad: np.ndarray  # (T, J)
    proposal: np.ndarray  # (T, J + W), NaN where the policy proposed nothing
    sent_rad: np.ndarray  # (T, J), NaN before the gate armed
    walk_sent: np.ndarray  # (T, W)
    mode: np.ndarray  # (T,) MODE_CODES
    reasons: tuple[tuple[str, ...], ...]  # (T,) the protections that acted
    belief: np.ndarray  # (T, len(BEHAVIOURS)), NaN where the policy has none


def run_recorded_trial(sim: SimAdapter, policy: Policy, scene: Any, *, gate: GateConfig,
                       rec: rr.RecordingStream) -> tuple[TrialRecord, TrialOutcome]:  # fmt: skip
    """Run ``scene`` with ``policy`` closed loop (the evaluation's own loop and ``gate``),
    log the head camera as it goes, then score it; returns the ticks and the outcome."""
    spec = sim.spec
    rows: dict[str, list[Any]] = {k: [] for k in ("time", "measured", "proposal", "sent", "walk", "mode", "reasons",
                                                  "belief")}  # fmt: skip
    none = np.full(spec.target_dim, np.nan)
    no_belief = np.full(len(BEHAVIOURS), np.nan)

    def observe(tick: Tick) -> None:
        obs = tick.obs
        if obs is None:
            return
        t = obs.camera_stamp_s if obs.frame_time_s is None else obs.frame_time_s
        log_frames(rec, [t], [obs.rgb], [obs.depth_mm])
        cmd = tick.command
        rows["time"].append(t)
        rows["measured"].append(np.asarray(obs.joint_pos_rad, np.float64))
        rows["proposal"].append(none if tick.proposal is None else np.asarray(tick.proposal, np.float64))
        rows["sent"].append(none[: spec.n_joints] if cmd is None else np.asarray(cmd.joint_ref_rad, np.float64))
        rows["walk"].append(none[spec.n_joints :] if cmd is None else np.asarray(cmd.walk_goal, np.float64))
        rows["mode"].append(MODE_CODES[DISARMED if cmd is None else cmd.mode])
        rows["reasons"].append(() if cmd is None else tuple(cmd.reasons))
        rows["belief"].append(no_belief if tick.belief is None else np.asarray(tick.belief, np.float64))

    drive(sim, policy, scene, gate=gate, on_tick=observe)
    record = TrialRecord(
        time_s=np.asarray(rows["time"], np.float64), measured_rad=np.stack(rows["measured"]),
        proposal=np.stack(rows["proposal"]), sent_rad=np.stack(rows["sent"]), walk_sent=np.stack(rows["walk"]),
        mode=np.asarray(rows["mode"]), reasons=tuple(rows["reasons"]), belief=np.stack(rows["belief"]),
    )  # fmt: skip
    return record, sim.score()


def log_trial_record(rec: rr.RecordingStream, record: TrialRecord, spec: RobotSpec) -> None:
    """The series of a trial: joints measured / proposed / sent, walking goal, gate, belief."""
    t = record.time_s
    for j, name in enumerate(spec.joint_names):
        log_series(rec, f"joints/{name}/measured", t, record.measured_rad[:, j])
    log_commands(rec, spec, t, proposal=record.proposal, sent_rad=record.sent_rad, walk_sent=record.walk_sent,
                 mode=record.mode)  # fmt: skip
    for reason in sorted({r for rs in record.reasons for r in rs}):
        log_series(rec, f"gate/intervention/{reason}", t, [float(reason in rs) for rs in record.reasons])
    for b, name in enumerate(BEHAVIOURS):
        log_series(rec, f"belief/{name}", t, record.belief[:, b])
    names = {code: mode for mode, code in MODE_CODES.items()}
    for k in range(len(t)):
        if k == 0 or record.mode[k] != record.mode[k - 1]:
            why = ", ".join(record.reasons[k])
            log_event(rec, t[k], f"gate {names[int(record.mode[k])]}" + (f" ({why})" if why else ""),
                      level="INFO" if record.mode[k] == MODE_CODES[ACTIVE] else "WARN")  # fmt: skip


def log_world(rec: rr.RecordingStream, sim: SimAdapter) -> None:
    """Where the robot, the person, their palms and the box were, from the simulator's trial
    log of the last run (x, y on the floor, z up, metres)."""
    import rerun as rr

    log = sim.env.trial_log()
    base = np.column_stack([log.base_pose[:, :2], np.zeros(len(log))])
    human = np.column_stack([log.human_xy, np.zeros(len(log))])
    for k, t in enumerate(log.time_s):
        rec.set_time(TIMELINE, duration=float(t))
        rec.log("world/robot", rr.Points3D(base[k : k + 1], radii=0.15))
        rec.log("world/human", rr.Points3D(human[k : k + 1], radii=0.15))
        rec.log("world/robot_palm", rr.Points3D(log.robot_palm[k], radii=0.03))
        rec.log("world/human_palm", rr.Points3D(log.human_palm[k], radii=0.03))
        rec.log("world/box", rr.Points3D(log.box_pos[k : k + 1], radii=0.08))


def reproduced(expected: dict[str, Any], outcome: TrialOutcome) -> bool:
    """The run's outcome is the report's entry of the trial (``success`` and ``reason``)."""
    return bool(expected["success"]) == outcome.success and expected["reason"] == outcome.reason


def record_trial(rec: rr.RecordingStream, sim: SimAdapter, policy: Policy, *, behaviour: str, seed: int,
                 appearance: str, gate: GateConfig, expected: dict[str, Any] | None = None) -> TrialOutcome:  # fmt: skip
    """Run one evaluation trial and log all of it into ``rec``; ``expected`` is the report's
    entry of the trial (``success``, ``reason``), compared with the outcome of this run."""
    scene = sim.scene(behaviour, seed, appearance)
    record, outcome = run_recorded_trial(sim, policy, scene, gate=gate, rec=rec)
    log_trial_record(rec, record, sim.spec)
    log_world(rec, sim)
    cue_s = sim.cue_s(scene)
    log_event(rec, cue_s, f"cue: the {behaviour} scene's request is visible")
    if outcome.response_time_s is not None:
        log_event(rec, cue_s + outcome.response_time_s, f"response, {outcome.response_time_s:.2f} s after the cue")
    text = f"outcome: {outcome.reason}" + (f" ({outcome.detail})" if outcome.detail else "")
    if expected is not None:
        text += ("; as in the report" if reproduced(expected, outcome)
                 else f"; the report has {expected['reason']}: this run did not reproduce it")
    log_event(rec, float(record.time_s[-1]), text, level="INFO" if outcome.success else "WARN")
    return outcome


@dataclass(frozen=True, kw_only=True)
class ReportTrial:
    """What running trial ``index`` of an evaluation report again takes."""

    index: int
    behaviour: str
    seed: int
    appearance: str
    robot: str
    depth_model: str
    policy: Any  # a PolicySpec, or a baseline's name (str)
    gate: GateConfig
    torch_threads: int  # as the evaluation's workers ran the network (the sums' order depends on it)
    expected: dict[str, Any]  # the report's entry of the trial


def report_trial(report: dict[str, Any], index: int, *, source: str) -> ReportTrial:
    """Trial ``index`` of ``report`` (an ``eval_report.json``), with the policy that ran it: the
    policy file's spec as the report recorded it (its checkpoints' sha256 checked again), the
    selected checkpoint with the report's schedule and gate, or a baseline. A served policy or
    an ablation is refused (the report does not hold what could run it again)."""
    from xbg.runtime.policy_spec import PolicySpec
    from xbg.spec.errors import DataError

    trials, config = report.get("trials"), report.get("config")
    if not isinstance(trials, list) or not isinstance(config, dict):
        raise DataError("not an evaluation report (no trials and config)", source=source)
    if not 0 <= index < len(trials):
        raise DataError(f"no trial {index}: the report has trials 0..{len(trials) - 1}", source=source)
    trial = trials[index]
    if config.get("policy_server") or config.get("ablation"):
        what = "a served policy" if config.get("policy_server") else "an ablation"
        raise DataError(f"the trials were run by {what}, which the report cannot start again", source=source)
    try:
        gate = GateConfig.from_json(config["gate"])
    except (KeyError, TypeError, ValueError) as exc:
        raise DataError(f"config.gate is not a gate's settings ({exc})", source=source) from None
    policy: Any
    if config.get("policy_spec") is not None:
        policy = PolicySpec.from_json(config["policy_spec"], base=Path("."), source=f"{source}: config.policy_spec")
        gate = policy.gate
    elif config.get("baseline"):
        policy = str(config["baseline"])
    else:
        selected = (report.get("selection") or {}).get("selected") or (report.get("checkpoints") or [None])[0]
        if selected is None:
            raise DataError("the report names no policy, checkpoint or baseline", source=source)
        policy = PolicySpec(checkpoint=Path(selected), schedule=config["schedule"], gate=gate)
    return ReportTrial(index=index, behaviour=str(trial["behaviour"]), seed=int(trial["seed"]),
                       appearance=str(trial.get("appearance") or config["evaluation"]["appearance"]),
                       robot=str(config.get("robot", "icub_sim")), depth_model=str(config.get("depth_model", "exact")),
                       policy=policy, gate=gate, torch_threads=int(config.get("worker_threads") or 1),
                       expected=trial)  # fmt: skip


@contextmanager
def _trial_world(trial: ReportTrial, device: str) -> Iterator[tuple[SimAdapter, Policy]]:
    """The simulator and the policy that ran ``trial``'s report, the network on as many torch
    threads as the evaluation's workers had; the simulator is closed on leaving."""
    import torch

    from xbg.evaluate.experiment import baseline_policy, image_size_of
    from xbg.evaluate.sim_adapter import SimAdapter
    from xbg.runtime.policy_spec import build_runner
    from xbg.spec.robot import robot_spec
    from xbg.spec.timing import TIMING

    spec = robot_spec(trial.robot)
    baseline = isinstance(trial.policy, str)  # a reference policy that needs no checkpoint
    size = TIMING.image_size if baseline else image_size_of(trial.policy.checkpoint)
    sim = SimAdapter(spec, image_size=size, depth_model=trial.depth_model)
    threads = torch.get_num_threads()
    try:
        torch.set_num_threads(trial.torch_threads)
        yield sim, (baseline_policy(trial.policy, trial.robot, sim) if baseline
                    else build_runner(trial.policy, device=device, robot=spec))
    finally:
        torch.set_num_threads(threads)
        sim.close()


def _write_trial(trial: ReportTrial, sim: SimAdapter, policy: Policy, out: Path) -> TrialOutcome:
    return write_rrd(out, f"trial_{trial.index}", lambda rec: record_trial(
        rec, sim, policy, behaviour=trial.behaviour, seed=trial.seed, appearance=trial.appearance, gate=trial.gate,
        expected=trial.expected))  # fmt: skip


def view_trial(report: dict[str, Any], index: int, out: Path, *, source: str,
               device: str = "cpu") -> tuple[ReportTrial, TrialOutcome]:  # fmt: skip
    """Run trial ``index`` of ``report`` again (``report_trial``) and write its recording to
    ``out``."""
    trial = report_trial(report, index, source=source)
    with _trial_world(trial, device) as (sim, policy):
        return trial, _write_trial(trial, sim, policy, out)


def record_failures(report: dict[str, Any], out_dir: Path, *, device: str = "cpu") -> dict[str, str]:
    """Every failed trial of ``report`` run again into ``out_dir/trial_<index>.rrd``, one after
    the other on one simulator and policy (as an evaluation runs them); returns {index: file
    name} (the report's ``recordings``, which its page links)."""
    source = f"{out_dir}: the report being written"
    failed = [report_trial(report, i, source=source) for i, t in enumerate(report["trials"]) if not t["success"]]
    if not failed:
        return {}
    with _trial_world(failed[0], device) as (sim, policy):
        for trial in failed:
            _write_trial(trial, sim, policy, Path(out_dir) / f"trial_{trial.index}.rrd")
    return {str(trial.index): f"trial_{trial.index}.rrd" for trial in failed}
