"""The limits a policy meets: one source, and the step cap they define."""

from __future__ import annotations

import numpy as np

from xbg.spec.limits import VEL_FRACTION, WALK_DEADBAND, WALK_SLEW_PER_CYCLE, step_cap_rad
from xbg.spec.robot import ICUB_SIM
from xbg.spec.timing import TIMING


def test_the_step_cap_is_the_fraction_of_each_joints_top_speed_over_one_tick() -> None:
    cap = step_cap_rad(ICUB_SIM.vel_max_rad_s)
    assert cap.shape == (ICUB_SIM.n_joints,) and cap.dtype == np.float64
    np.testing.assert_allclose(cap, VEL_FRACTION * np.asarray(ICUB_SIM.vel_max_rad_s) / TIMING.camera_hz, rtol=1e-15)
    # Another fraction or period scales it, as the gate's own settings do.
    np.testing.assert_allclose(step_cap_rad(ICUB_SIM.vel_max_rad_s, vel_fraction=1.0, dt_s=0.1),
                               0.1 * np.asarray(ICUB_SIM.vel_max_rad_s))  # fmt: skip


def test_the_walking_limits_are_fractions_of_full_scale() -> None:
    assert 0 < WALK_DEADBAND < 1 and 0 < VEL_FRACTION <= 1
    # The slew takes a walking value from 0 to full scale in about half a second at 30 Hz.
    assert round(1.0 / WALK_SLEW_PER_CYCLE / TIMING.camera_hz, 1) == 0.5
