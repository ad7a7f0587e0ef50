"""The control loop: read -> watchdog -> preprocess -> inference -> gate -> write, at 30 Hz.

This is the one closed loop of the project: ``xbg run`` on the robot (``YarpBackend``, wall
clock), ``xbg run --backend sim`` and every evaluation trial, trace and blending run in the
simulator (``SimBackend``, a ``FakeClock`` that advances exactly one period per tick) all
run ``run_loop``. Trial scoring, traces, thumbnails and behaviour readings are observers of
the loop (``on_tick``), never a second copy of the tick.

One owner of time (``Pacer``), one gate, one policy, one backend. Nothing raised by the
backend or the policy escapes a tick (R-13): a failed read HOLDs, a failed inference HOLDs
the same cycle, a failed write HOLDs every part. The loop ends on the stop flag (signals),
on ``duration_s`` or ``max_ticks``, and always finishes by sending zero walk + HOLD and
finalising the recorder (R-14). A tick that hangs (a forward pass that never returns) is
covered by ``DeadlineGuard``'s thread, which sends the HOLD command while it hangs.

Arming: the gate is armed on the first tick with valid, fresh inputs (starting ``xbg run``
is the operator's arm action); after a disarm, ``arm_request()`` is polled each tick and
re-arms from the measured position when it returns True.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from xbg.runtime.backend import Backend
from xbg.runtime.clock import Clock, Pacer, PacerConfig
from xbg.runtime.deadline_guard import DeadlineGuard
from xbg.runtime.gate import SafetyGate
from xbg.runtime.recorder import SessionRecorder
from xbg.runtime.stop import StopFlag
from xbg.spec.behaviours import BEHAVIOURS
from xbg.spec.control import Command, Observation, Policy, RunnerFrame

log = logging.getLogger(__name__)


@dataclass(frozen=True, kw_only=True)
class Tick:
    """What one tick saw and did, for observers (``run_loop(on_tick=...)``).

    ``obs`` is None when the read failed; ``proposal`` the policy's (24,) output before the
    gate (None: not run, warm-up, or failed); ``command`` what was sent (None: nothing armed
    yet); ``belief`` the policy's ``latest_belief`` after this tick (None: it has none).
    """

    index: int
    obs: Observation | None
    proposal: np.ndarray | None
    command: Command | None
    belief: np.ndarray | None


@dataclass(frozen=True, kw_only=True)
class LoopConfig:
    rate_hz: float = 30.0
    duration_s: float | None = None
    max_ticks: int | None = None
    status_every_s: float = 1.0
    max_consecutive_overruns: int = 3
    """This many overrun ticks in a row -> HOLD (R-12)."""
    guard_deadline_s: float | None = 0.100
    """A tick still running after this long gets a HOLD sent by ``DeadlineGuard``'s thread
    (hung inference); None disables the thread."""


@dataclass(kw_only=True)
class LoopReport:
    ticks: int = 0
    stop_reason: str = ""
    modes: dict[str, int] = field(default_factory=dict)
    counters: dict[str, int] = field(default_factory=dict)
    timing: dict[str, float] = field(default_factory=dict)
    episode: str | None = None
    commands: int = 0
    counters_extra: dict[str, int] = field(default_factory=dict)
    """Loop-level events that are not gate interventions (recording failures)."""
    recording_error: str | None = None
    """Why the recording stopped or could not be finalised (the session itself went on)."""


def run_loop(
    backend: Backend,
    policy: Policy,
    gate: SafetyGate,
    *,
    clock: Clock,
    config: LoopConfig | None = None,
    stop: StopFlag | None = None,
    recorder: SessionRecorder | None = None,
    arm_request: Callable[[], bool] = lambda: False,
    status: Callable[[str], None] = log.info,
    on_tick: Callable[[Tick], None] | None = None,
) -> LoopReport:
    """Drive ``backend`` with ``policy`` through ``gate`` until stopped; see module docstring.
    ``on_tick`` is called after every tick with what it saw and sent."""
    cfg = config or LoopConfig()
    stop = stop or StopFlag()
    pacer = Pacer(clock, PacerConfig(rate_hz=cfg.rate_hz))
    report = LoopReport()
    walk_sent = np.zeros(gate.spec.n_walk)
    ever_armed = False
    start_s = clock.now_s()
    next_status_s = start_s + cfg.status_every_s
    guard = DeadlineGuard(backend, clock, deadline_s=cfg.guard_deadline_s or 0.0)
    with guard if cfg.guard_deadline_s is not None else _no_guard():
        try:
            while True:
                if stop.requested:
                    report.stop_reason = stop.reason
                    break
                if cfg.max_ticks is not None and report.ticks >= cfg.max_ticks:
                    report.stop_reason = "max_ticks"
                    break
                if cfg.duration_s is not None and clock.now_s() - start_s >= cfg.duration_s:
                    report.stop_reason = "duration"
                    break
                guard.begin(pacer.begin(), gate.hold_command())
                tick, ever_armed = _tick(
                    backend, policy, gate, pacer, guard, recorder, report, walk_sent, ever_armed, arm_request, cfg
                )
                guard.end()
                walk_sent = np.zeros(gate.spec.n_walk) if tick.command is None else tick.command.walk_goal
                if on_tick is not None:
                    on_tick(tick)
                report.modes[gate.mode] = report.modes.get(gate.mode, 0) + 1
                report.ticks += 1
                if clock.now_s() >= next_status_s:
                    status(_status_line(clock.now_s() - start_s, pacer, gate, tick.belief))
                    next_status_s += cfg.status_every_s
                pacer.end()
        finally:
            guard.end()
            final = gate.stop_command()
            if final is not None:
                _write(backend, gate, final, report, guard)
            if recorder is not None:
                try:
                    path = recorder.close(stop_reason=report.stop_reason or "exception")
                    report.episode = None if path is None else str(path)
                except Exception as exc:  # e.g. disk full: the episode is lost, the robot is already held
                    log.exception("could not finalise the recording")
                    report.recording_error = f"could not finalise the recording: {type(exc).__name__}: {exc}"
                report.recording_error = report.recording_error or recorder.error
                if recorder.failures:
                    report.counters_extra["recording_frame_failures"] = recorder.failures
                if recorder.dropped:
                    report.counters_extra["recording_frames_dropped"] = recorder.dropped
                if report.recording_error is not None:
                    report.counters_extra["recording_failed"] = 1
            if guard.fired:
                report.counters_extra["deadline_guard_holds"] = guard.fired
            report.counters = {**dict(gate.counters), **report.counters_extra}
            report.timing = pacer.summary()
    return report


def _tick(
    backend: Backend,
    policy: Policy,
    gate: SafetyGate,
    pacer: Pacer,
    guard: DeadlineGuard,
    recorder: SessionRecorder | None,
    report: LoopReport,
    walk_sent: np.ndarray,
    ever_armed: bool,
    arm_request: Callable[[], bool],
    cfg: LoopConfig,
) -> tuple[Tick, bool]:
    """One tick: read, watchdog, (arm), policy, gate, write. Returns (what it did, armed)."""
    clock = pacer.clock
    obs, faults = _read(backend, pacer)
    # Ages are judged when the data is in hand, after the read itself took its time.
    faults = gate.check_inputs(obs, clock.now_s()) + faults
    if pacer.consecutive_overruns >= cfg.max_consecutive_overruns:
        faults.append("overruns")
    if obs is not None and not faults and not gate.armed and (not ever_armed or arm_request()):
        try:
            gate.arm(obs.joint_pos_rad)
            ever_armed = True
        except Exception as exc:  # e.g. NaN joints with input validation switched off
            log.warning("cannot arm at tick %d: %s", report.ticks, exc)
            faults.append("arm_failed")
    proposal = consumed = None
    if obs is not None and not faults and gate.armed:
        proposal, consumed, policy_faults = _infer(policy, obs, walk_sent, pacer, report.ticks)
        faults += policy_faults
    with pacer.stage("gate"):
        cmd = gate.step(now_s=clock.now_s(), proposal=proposal, faults=faults, inference_s=pacer.elapsed_s())
    with pacer.stage("write"):
        _write(backend, gate, cmd, report, guard)
    if recorder is not None and consumed is not None:  # after the write: the robot never waits on it
        try:
            recorder.add(report.ticks, *consumed, proposal=proposal, command=cmd)
        except Exception:  # a recorder problem (disk full, I/O error) must not stop the robot
            log.exception("recording failed at tick %d", report.ticks)
            recorder.failures += 1
    belief = getattr(policy, "latest_belief", None)  # runners have it; scripted policies not
    return Tick(index=report.ticks, obs=obs, proposal=proposal, command=cmd, belief=belief), ever_armed


@contextmanager
def _no_guard() -> Iterator[None]:
    yield


def _read(backend: Backend, pacer: Pacer) -> tuple[Observation | None, list[str]]:
    with pacer.stage("read"):
        try:
            return backend.read(), []
        except Exception as exc:  # any middleware failure is a HOLD, never a crash
            log.warning("read failed at tick %d: %s", pacer.ticks, exc)
            return None, ["read_exception"]


def _infer(
    policy: Policy, obs: Observation, walk_sent: np.ndarray, pacer: Pacer, tick: int
) -> tuple[np.ndarray | None, tuple[RunnerFrame, Any] | None, list[str]]:
    """The policy's proposal, the frame it consumed (raw and prepared: what a recording
    stores; None when it raised) and the faults."""
    frame_time_s = obs.camera_stamp_s if obs.frame_time_s is None else obs.frame_time_s
    frame = RunnerFrame(
        time_s=frame_time_s, rgb=obs.rgb, depth_mm=obs.depth_mm, motor_current=obs.motor_current,
        joint_pos_rad=obs.joint_pos_rad, walk_goal=walk_sent,
    )  # fmt: skip
    try:
        with pacer.stage("preprocess"):
            prepared = policy.preprocess(frame)
        with pacer.stage("inference"):
            proposal = policy.infer(prepared)
    except Exception:
        log.exception("inference failed at tick %d", tick)
        return None, None, ["inference_exception"]
    return proposal, (frame, prepared), []


def _write(backend: Backend, gate: SafetyGate, cmd: Command | None, report: LoopReport, guard: DeadlineGuard) -> None:
    if cmd is None:
        return
    with guard.write_lock:
        _send(backend, gate, cmd, report)


def _send(backend: Backend, gate: SafetyGate, cmd: Command, report: LoopReport) -> None:
    try:
        backend.send(cmd.joint_ref_rad, cmd.walk_goal)
        gate.write_ok()
        report.commands += 1
    except Exception as exc:
        log.warning("write failed at cycle %d: %s", gate.cycle, exc)
        hold = gate.write_failed()
        if hold is not None:
            try:  # one immediate attempt to put every part into HOLD
                backend.send(hold.joint_ref_rad, hold.walk_goal)
            except Exception as again:
                log.warning("HOLD write failed too: %s", again)


def _status_line(t_s: float, pacer: Pacer, gate: SafetyGate, belief: np.ndarray | None = None) -> str:
    """Rate, latency, mode and interventions; with ``belief`` (the runner's behaviour head on
    the newest frame) also what the network reads, e.g. ``reads=handshake 0.87``."""
    s = pacer.summary()
    top = ", ".join(f"{k} {v}" for k, v in gate.counters.most_common(4))
    reads = "" if belief is None else f" reads={BEHAVIOURS[int(np.argmax(belief))]} {float(np.max(belief)):.2f}"
    return (
        f"t={t_s:6.1f}s rate={s.get('rate_hz', 0.0):5.1f}Hz latency p50={s.get('latency_p50_ms', 0.0):5.1f}ms "
        f"p99={s.get('latency_p99_ms', 0.0):5.1f}ms overruns={int(s['overruns'])} mode={gate.mode} "
        f"interventions={gate.interventions()}" + (f" ({top})" if top else "") + reads
    )
