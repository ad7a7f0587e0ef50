"""Input watchdog: is this observation fresh, consistent and plausible enough to act on?

Returns the list of faults of one cycle; an empty list means the policy may run. Ages are
computed from the last *successful* read's stamp: a failed read that still carries data
(YARP fills the buffer with the previous sample) or a backend that stamps a failed read with
"now" cannot make stale data look fresh.
"""

from __future__ import annotations

import numpy as np

from xbg.spec.control import Observation
from xbg.runtime.gate_config import GateConfig
from xbg.spec.robot import RobotSpec

_STAMP_SLACK_S = 1e-3
"""Stamps up to this far in the future are accepted (clock rounding between threads)."""


class InputWatchdog:
    """Stateful freshness / validity checks (R-08, R-09, FI-04, FI-07, FI-09, FI-10)."""

    def __init__(self, spec: RobotSpec, config: GateConfig) -> None:
        self.spec = spec
        self.config = config
        lo, hi = spec.limits_rad()
        self._lo = lo - config.joint_limit_tolerance_rad
        self._hi = hi + config.joint_limit_tolerance_rad
        self.reset()

    def reset(self) -> None:
        self._camera_stamp_s: float | None = None
        self._depth_stamp_s: float | None = None
        self._joint_stamp_s: float | None = None
        self._last_now_s: float | None = None
        self._unchanged_cycles = 0

    def check(self, obs: Observation | None, now_s: float) -> list[str]:
        """Faults of this cycle, in a stable order; updates the stamp history."""
        cfg = self.config
        faults: list[str] = []
        if cfg.on("clock_sane") and self._last_now_s is not None and now_s < self._last_now_s:
            faults.append("clock_backwards")
        self._last_now_s = now_s if self._last_now_s is None else max(now_s, self._last_now_s)
        if obs is None:
            faults.append("no_observation")
        else:
            faults += self._update_stamps(obs, now_s)
            if cfg.on("input_valid"):
                faults += self._validate(obs)
        faults += self._ages(now_s)
        return faults

    def _update_stamps(self, obs: Observation, now_s: float) -> list[str]:
        cfg = self.config
        faults: list[str] = []
        stamps = (obs.camera_stamp_s, obs.depth_stamp_s, obs.joint_stamp_s)
        if not all(np.isfinite(stamps)):
            return ["bad_stamp"]
        future = max(stamps) > now_s + _STAMP_SLACK_S
        if future and cfg.on("clock_sane"):
            # A stamp from the future means the clocks disagree; its age is meaningless.
            return ["stamp_from_future"]
        if obs.camera_ok:
            previous = self._camera_stamp_s
            if previous is not None and obs.camera_stamp_s < previous and cfg.on("clock_sane"):
                faults.append("camera_stamp_backwards")
            elif previous is not None and obs.camera_stamp_s == previous:
                self._unchanged_cycles += 1
            else:
                self._unchanged_cycles = 0
            if previous is None or obs.camera_stamp_s > previous:
                self._camera_stamp_s = obs.camera_stamp_s
            self._depth_stamp_s = _later(self._depth_stamp_s, obs.depth_stamp_s)
        else:
            self._unchanged_cycles += 1
        if obs.joint_ok:
            self._joint_stamp_s = _later(self._joint_stamp_s, obs.joint_stamp_s)
        if cfg.on("frozen_frame") and self._unchanged_cycles >= cfg.frozen_cycles:
            faults.append("frozen_frame")
        if cfg.on("depth_sync") and abs(obs.camera_stamp_s - obs.depth_stamp_s) > cfg.depth_sync_s:
            faults.append("depth_desync")
        return faults

    def _ages(self, now_s: float) -> list[str]:
        cfg = self.config
        faults: list[str] = []
        if cfg.on("camera_fresh"):
            for name, stamp in (("camera", self._camera_stamp_s), ("depth", self._depth_stamp_s)):
                if stamp is None or now_s - stamp > cfg.camera_max_age_s:
                    faults.append(f"{name}_stale")
        if cfg.on("joint_fresh") and (self._joint_stamp_s is None or now_s - self._joint_stamp_s > cfg.joint_max_age_s):
            faults.append("joint_stale")
        return faults

    def _validate(self, obs: Observation) -> list[str]:
        spec = self.spec
        faults: list[str] = []
        rgb, depth = obs.rgb, obs.depth_mm
        if not (isinstance(rgb, np.ndarray) and rgb.dtype == np.uint8 and rgb.ndim == 3 and rgb.shape[2] == 3):
            faults.append("rgb_invalid")
        elif rgb.shape[0] < 8 or rgb.shape[1] < 8 or not rgb.any():
            faults.append("rgb_invalid")  # an all-black frame is a dead camera, not a scene
        # An all-zero depth frame is valid: a stereo camera's 0 is "no data", and a box held up
        # before the head camera, nearer than the sensor's minimum range, blanks the whole frame
        # for as long as it is held (a dead stream stops stamping: camera_fresh).
        if not (isinstance(depth, np.ndarray) and depth.dtype == np.uint16 and depth.ndim == 2):
            faults.append("depth_invalid")
        elif isinstance(rgb, np.ndarray) and rgb.ndim == 3 and depth.shape != rgb.shape[:2]:
            faults.append("depth_invalid")
        q = np.asarray(obs.joint_pos_rad, np.float64)
        if q.shape != (spec.n_joints,) or not np.isfinite(q).all():
            faults.append("joint_invalid")
        elif np.any(q < self._lo) or np.any(q > self._hi):
            faults.append("joint_beyond_limits")
        current = np.asarray(obs.motor_current, np.float64)
        if current.shape != (spec.n_currents,) or not np.isfinite(current).all():
            faults.append("current_invalid")
        return faults


def _later(previous: float | None, stamp: float) -> float:
    return stamp if previous is None else max(previous, stamp)
