"""Limits on what a policy may command: the safety gate enforces them, the scripted operator
moves within them, and offline evaluation reads walking values through the same dead-band.

One source for the figures that the gate's defaults (``runtime.gate_config.GateConfig``), the
operator (``sim.expert``) and evaluation (``evaluate.offline``) would otherwise each restate:
a demonstration faster than the gate lets a policy move is one the gated policy cannot
reproduce.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from xbg.spec.timing import TIMING

VEL_FRACTION = 0.5
"""Per-tick step cap of each joint as a fraction of its top speed (``step_cap_rad``)."""

WALK_SLEW_PER_CYCLE = 0.067
"""Largest change of a walking value per 30 Hz tick, in full-scale units (full scale in 0.5 s)."""

WALK_DEADBAND = 0.2
"""Walking values with ``|v|`` below this fraction of full scale mean "stand still" (the paper's 20 %)."""


def step_cap_rad(vel_max_rad_s: Sequence[float] | np.ndarray, *, vel_fraction: float = VEL_FRACTION,
                 dt_s: float = TIMING.frame_dt_s) -> np.ndarray:  # fmt: skip
    """Largest step (rad) of each joint in one tick of ``dt_s`` s: ``vel_fraction`` of its top
    speed ``vel_max_rad_s`` (rad/s, e.g. ``RobotSpec.vel_max_rad_s``) times ``dt_s``."""
    return vel_fraction * np.asarray(vel_max_rad_s, np.float64) * dt_s
