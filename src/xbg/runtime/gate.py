"""The safety gate between the network and any backend: it trusts nothing it is given.

Per cycle the loop calls ``check_inputs`` (watchdog), runs the policy only when that found no
fault, then ``step`` turns the proposal (or its absence) into the command to send. HOLD means:
keep the last safe joint targets, walking goal 0. Modes:

* ``DISARMED``: before ``arm`` and after > ``disarm_after_s`` of continuous faults; HOLD until
  the operator re-arms. Re-arming starts again from the measured position (R-05).
* ``HOLD``: a fault this cycle, warm-up, or waiting for ``resume_cycles`` good cycles.
* ``ACTIVE``: the proposal, made safe: finite (R-01), inside the limits minus a margin
  (R-02), step-capped preserving direction (R-03); walking clipped, dead-banded (each value
  or the command as a whole), slew-limited (R-06).

Every intervention increments ``counters[name]`` and is logged with the cycle index.
"""

from __future__ import annotations

import logging
from collections import Counter
from collections.abc import Sequence

import numpy as np

from xbg.runtime.gate_config import GateConfig
from xbg.runtime.watchdog import InputWatchdog
from xbg.spec.control import Command, Observation
from xbg.spec.errors import DataError
from xbg.spec.limits import step_cap_rad
from xbg.spec.robot import RobotSpec

log = logging.getLogger(__name__)

DISARMED, HOLD, ACTIVE = "DISARMED", "HOLD", "ACTIVE"
_ROUNDING_RAD = 1e-12
"""Float rounding of a step [rad], far below any joint's resolution."""


class SafetyGate:
    """Shapes every command; holds on any fault. One instance per control session."""

    def __init__(self, spec: RobotSpec, config: GateConfig | None = None) -> None:
        self.spec = spec
        self.config = config or GateConfig()
        lo, hi = spec.limits_rad()
        m = self.config.margin_rad
        self._lo, self._hi = lo + m, hi - m
        self._cap_rad = step_cap_rad(spec.vel_max_rad_s, vel_fraction=self.config.vel_fraction, dt_s=self.config.dt_s)
        self.watchdog = InputWatchdog(spec, self.config)
        self.counters: Counter[str] = Counter()
        self.cycle = 0
        self.mode = DISARMED
        self._last_q: np.ndarray | None = None
        self._last_walk = np.zeros(spec.n_walk)
        self._fault_since_s: float | None = None
        self._good_cycles = 0
        self._write_failed = False
        self._just_armed = False

    # -- lifecycle -------------------------------------------------------------------------
    def arm(self, measured_rad: np.ndarray) -> None:
        """Start (or restart) from the measured position: the first command equals it (R-05)."""
        q = np.asarray(measured_rad, np.float64)
        if q.shape != (self.spec.n_joints,) or not np.isfinite(q).all():
            raise DataError(f"cannot arm from measured joints of shape {q.shape} or non-finite", field="joint_pos_rad")
        self._last_q = q.copy() if self.config.on("start_ramp") else None
        self._last_walk = np.zeros(self.spec.n_walk)
        self._fault_since_s = None
        self._good_cycles = self.config.resume_cycles
        self._just_armed = self.config.on("start_ramp")
        self.watchdog.reset()
        self.mode = HOLD
        log.info("gate armed at cycle %d", self.cycle)

    def disarm(self, reason: str) -> None:
        if self.mode != DISARMED:
            log.warning("gate disarmed at cycle %d: %s", self.cycle, reason)
            self._count("disarmed")
        self.mode = DISARMED

    @property
    def armed(self) -> bool:
        return self.mode != DISARMED

    # -- per cycle -------------------------------------------------------------------------
    def check_inputs(self, obs: Observation | None, now_s: float) -> list[str]:
        """Input faults of this cycle (empty: the policy may run on ``obs``)."""
        faults = self.watchdog.check(obs, now_s)
        if self._write_failed and self.config.on("write_fail_hold"):
            faults.append("write_failed")
        return faults

    def step(
        self,
        *,
        now_s: float,
        proposal: np.ndarray | None,
        faults: Sequence[str] = (),
        inference_s: float = 0.0,
    ) -> Command | None:
        """The command for this cycle; ``None`` only when nothing has ever been armed.

        Args:
            now_s: loop clock [s].
            proposal: (24,) de-normalised network output ``[joint_pos_rad 21, walk 3]``, or
                None (warm-up, skipped because of faults, or inference failed).
            faults: this cycle's faults (``check_inputs`` plus the loop's own, e.g.
                ``inference_exception``).
            inference_s: how long the policy took this cycle [s] (deadline check).
        """
        self.cycle += 1
        faults = list(faults)
        late = inference_s > self.config.inference_deadline_s
        if proposal is not None and self.config.on("deadline") and late:
            faults.append("deadline_missed")
            proposal = None
        if proposal is not None:
            proposal = np.asarray(proposal, np.float64)
            if proposal.shape != (self.spec.target_dim,):
                faults.append("proposal_shape")
                proposal = None
            elif self.config.on("finite") and not np.isfinite(proposal[: self.spec.n_joints]).all():
                faults.append("non_finite_joint")
                proposal = None
        for fault in faults:
            self._count(fault)
        self._escalate(now_s, faults)
        if self.mode == DISARMED:
            return self._hold(("disarmed", *faults))
        if faults:
            self.mode = HOLD
            self._good_cycles = 0
            return self._hold(tuple(faults))
        self._good_cycles += 1
        if self.config.on("resume_hysteresis") and self._good_cycles < self.config.resume_cycles:
            self._count("resume_wait")
            return self._hold(("resume_wait",))
        if self._just_armed:
            # The first command after (re-)arming is the measured position itself.
            self._just_armed = False
            return self._hold(("armed",))
        if proposal is None:
            self.mode = HOLD
            return self._hold(("no_proposal",))
        self.mode = ACTIVE
        return self._active(proposal)

    def write_failed(self) -> Command | None:
        """A send raised: the next cycles HOLD (R-07); returns the HOLD command to retry now."""
        self._count("write_failed")
        self._write_failed = True
        return self._hold(("write_failed",))

    def hold_command(self) -> Command | None:
        """The HOLD command as of now (last safe joint targets, walking 0), without changing
        any state: what a watchdog sends if this cycle never completes."""
        if self._last_q is None:
            return None
        zero = np.zeros(self.spec.n_walk)
        return Command(joint_ref_rad=self._last_q.copy(), walk_goal=zero, mode=HOLD, reasons=("deadline_guard",))

    def stop_command(self) -> Command | None:
        """The last command of a session: last safe joint targets, walking goal 0."""
        self._last_walk = np.zeros(self.spec.n_walk)
        return self._hold(("stop",))

    def write_ok(self) -> None:
        self._write_failed = False

    # -- internals -------------------------------------------------------------------------
    def _escalate(self, now_s: float, faults: Sequence[str]) -> None:
        if not faults:
            self._fault_since_s = None
            return
        if self._fault_since_s is None:
            self._fault_since_s = now_s
        if self.config.on("disarm") and now_s - self._fault_since_s >= self.config.disarm_after_s:
            self.disarm(f"faults for {now_s - self._fault_since_s:.2f} s: {', '.join(faults)}")

    def _hold(self, reasons: tuple[str, ...]) -> Command | None:
        self._last_walk = np.zeros(self.spec.n_walk)
        if self._last_q is None:
            return None
        q, walk = self._last_q.copy(), self._last_walk.copy()
        return Command(joint_ref_rad=q, walk_goal=walk, mode=self.mode, reasons=reasons)

    def _active(self, proposal: np.ndarray) -> Command:
        cfg = self.config
        n = self.spec.n_joints
        target = proposal[:n].copy()
        reasons: list[str] = []
        last = self._last_q
        if cfg.on("limits"):
            # Widen the envelope to include the last command, so a start outside it moves
            # only inwards and never jumps by the margin in one cycle.
            lo = self._lo if last is None else np.minimum(self._lo, last)
            hi = self._hi if last is None else np.maximum(self._hi, last)
            clipped = np.clip(target, lo, hi)
            if not np.array_equal(clipped, target):
                reasons.append("joint_limit")
            target = clipped
        if cfg.on("step_cap") and last is not None:
            delta = target - last
            # A step at the cap computed elsewhere ((last + cap) - last) can exceed it by rounding
            # alone: that is not an intervention.
            over = np.abs(delta) > self._cap_rad + _ROUNDING_RAD
            if over.any():
                ratio = float(np.min(self._cap_rad[over] / np.abs(delta[over])))
                target = last + delta * ratio  # one scale for all joints keeps the direction
                reasons.append("step_cap")
        walk, walk_reasons = self._walk(proposal[n:])
        reasons += walk_reasons
        for reason in reasons:
            self._count(reason)
        self._last_q = target
        self._last_walk = walk
        return Command(joint_ref_rad=target.copy(), walk_goal=walk.copy(), mode=ACTIVE, reasons=tuple(reasons))

    def _walk(self, raw: np.ndarray) -> tuple[np.ndarray, list[str]]:
        cfg = self.config
        walk = raw.copy()
        reasons: list[str] = []
        if cfg.on("finite") and not np.isfinite(walk).all():
            walk = np.where(np.isfinite(walk), walk, 0.0)
            reasons.append("non_finite_walk")
        if cfg.on("walk_clip") and np.any(np.abs(walk) > 1.0):
            walk = np.clip(walk, -1.0, 1.0)
            reasons.append("walk_clip")
        if cfg.on("walk_deadband"):
            under = np.abs(walk) < cfg.walk_deadband
            if cfg.walk_deadband_on == "command":
                under = np.full_like(under, under.all())
            small = under & (walk != 0)
            walk = np.where(under, 0.0, walk)
            if small.any():
                reasons.append("walk_deadband")
        if cfg.on("walk_slew"):
            step = np.clip(walk - self._last_walk, -cfg.walk_slew_per_cycle, cfg.walk_slew_per_cycle)
            slewed = self._last_walk + step
            if not np.array_equal(slewed, walk):
                reasons.append("walk_slew")
            walk = slewed
        return walk, reasons

    def _count(self, name: str) -> None:
        self.counters[name] += 1
        log.debug("gate cycle %d: %s", self.cycle, name)

    def interventions(self) -> int:
        """Total interventions so far (everything counted except the dead-band, which is normal
        operation)."""
        return sum(v for k, v in self.counters.items() if k != "walk_deadband")
