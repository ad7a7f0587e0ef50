"""The fault catalogue of docs/safety.md as scenarios: ``scenario(config)`` raises
AssertionError when its pass criterion fails.

Each runs the real loop + gate against ``rt_fakes`` on a fake clock. ``test_fault_catalogue``
runs them with the default gate; ``test_gate_mutation`` switches each protection off in turn
and requires at least one scenario to fail (R-28).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

import numpy as np

from rt_fakes import restamp, run, target
from rt_helpers import SPEC, home_rad
from xbg.spec.control import Observation
from xbg.runtime.gate_config import GateConfig

DT = 1.0 / 30.0
LO, HI = SPEC.limits_rad()
CAP = 0.5 * np.asarray(SPEC.vel_max_rad_s) * DT
HOME = home_rad()

Scenario = Callable[[GateConfig], None]
SCENARIOS: dict[str, Scenario] = {}


def scenario(fi: str) -> Callable[[Scenario], Scenario]:
    def register(fn: Scenario) -> Scenario:
        SCENARIOS[f"{fi}_{fn.__name__}"] = fn
        return fn

    return register


def _safe(trace_joints: np.ndarray, margin: float = 0.05) -> None:
    assert np.isfinite(trace_joints).all(), "non-finite joint command sent"
    assert (trace_joints >= LO + margin - 1e-9).all() and (trace_joints <= HI - margin + 1e-9).all(), "outside limits"


def _steps_capped(joints: np.ndarray, start: np.ndarray) -> None:
    steps = np.abs(np.diff(np.vstack([start, joints]), axis=0))
    assert (steps <= CAP + 1e-9).all(), f"step {steps.max():.4f} rad above cap"


def _freeze_camera(first: int, last: int) -> Callable[[int, Observation], Observation]:
    """Camera stamp (and image) stuck at tick ``first - 1`` for ticks first..last."""
    held: dict[str, float] = {}

    def fault(tick: int, obs: Observation) -> Observation:
        if tick == first - 1:
            held["t"] = obs.camera_stamp_s
        if first <= tick <= last:
            return restamp(obs, camera_stamp_s=held["t"], depth_stamp_s=held["t"])
        return obs

    return fault


# -- camera ---------------------------------------------------------------------------------
@scenario("FI01")
def camera_stale_one_cycle_no_hold(cfg: GateConfig) -> None:
    t = run(cfg, ticks=20, obs_fault=_freeze_camera(10, 10))
    assert t.hold_ticks() == [], f"HOLD on a single repeated frame: {t.hold_ticks()}"


@scenario("FI01")
def camera_frozen_three_cycles_holds_on_third(cfg: GateConfig) -> None:
    # With a loose age bound only the frozen-stamp check can fire.
    t = run(replace(cfg, camera_max_age_s=0.5), ticks=20, obs_fault=_freeze_camera(10, 14))
    assert 11 not in t.hold_ticks() and 12 in t.hold_ticks(), f"frozen frame HOLD ticks {t.hold_ticks()}"


@scenario("FI01")
def camera_stale_ten_cycles_hold_within_one_cycle(cfg: GateConfig) -> None:
    t = run(cfg, ticks=30, obs_fault=_freeze_camera(10, 19))
    holds = t.hold_ticks()
    assert set(range(13, 20)) <= set(holds), f"HOLD ticks {holds}"  # age > 100 ms from the 4th stale tick
    assert all(np.all(t.walks()[i] == 0) for i in holds), "walking goal not zero in HOLD"


@scenario("FI01")
def camera_stale_long_disarms_until_rearm(cfg: GateConfig) -> None:
    t = run(cfg, ticks=120, obs_fault=_freeze_camera(10, 60))
    assert t.gate.counters["disarmed"] == 1 and all(m != "ACTIVE" for m in t.modes()[61:]), "resumed without re-arm"
    polls = {"n": 0}

    def rearm() -> bool:  # the operator presses "arm" on the 20th poll after inputs recovered
        polls["n"] += 1
        return polls["n"] >= 20

    t2 = run(cfg, ticks=100, obs_fault=_freeze_camera(10, 60), arm_request=rearm, script=lambda k: target(HOME + 0.3))
    assert all(m != "ACTIVE" for m in t2.modes()[61:80])
    assert "ACTIVE" in t2.modes()[80:], "re-arm did not resume"
    first = next(i for i, m in enumerate(t2.modes()) if i > 61 and m == "ACTIVE")
    _steps_capped(t2.joints()[first:], t2.joints()[first - 1])


@scenario("FI02")
def camera_read_failure_holds_by_last_good_stamp(cfg: GateConfig) -> None:
    # The driver reports failure but stamps the old buffer "now": age must come from the last good read.
    def fault(tick: int, obs: Observation) -> Observation:
        return replace(obs, camera_ok=False) if tick >= 10 else obs

    t = run(replace(cfg, frozen_cycles=100), ticks=20, obs_fault=fault)
    assert 13 in t.hold_ticks() and 11 not in t.hold_ticks(), f"HOLD ticks {t.hold_ticks()}"


@scenario("FI03")
def camera_disconnect_exception_then_reconnect(cfg: GateConfig) -> None:
    def fault(tick: int, obs: Observation) -> Observation:
        if 10 <= tick < 15:
            raise ConnectionError("camera port disconnected")
        return obs

    t = run(cfg, ticks=30, obs_fault=fault, script=lambda k: target(HOME + 0.01 * np.sin(k)))
    assert set(range(10, 15)) <= set(t.hold_ticks()), "no HOLD on read exception"
    assert "ACTIVE" in t.modes()[15:] and t.report.counters["read_exception"] == 5


@scenario("FI04")
def depth_lagging_rgb_holds(cfg: GateConfig) -> None:
    def fault(tick: int, obs: Observation) -> Observation:
        return restamp(obs, depth_stamp_s=obs.camera_stamp_s - 2 * DT) if tick >= 10 else obs

    t = run(cfg, ticks=15, obs_fault=fault)
    assert t.hold_ticks() == list(range(10, 15)), f"HOLD ticks {t.hold_ticks()}"


@scenario("FI05")
def random_ten_percent_drops_continue(cfg: GateConfig) -> None:
    rng = np.random.default_rng(5)
    dropped = {int(i) for i in np.flatnonzero(rng.random(300) < 0.1)} - {0}
    dropped = {i for i in dropped if i - 1 not in dropped}  # isolated single drops
    held: dict[str, float] = {}

    def fault(tick: int, obs: Observation) -> Observation:
        if tick in dropped:
            return restamp(obs, camera_stamp_s=held["t"], depth_stamp_s=held["t"])
        held["t"] = obs.camera_stamp_s
        return obs

    t = run(cfg, ticks=300, obs_fault=fault)
    assert len(dropped) >= 15 and t.hold_ticks() == [], f"{len(t.hold_ticks())} HOLD ticks for isolated drops"


@scenario("FI06")
def burst_of_ten_drops_resumes_after_three_fresh(cfg: GateConfig) -> None:
    t = run(cfg, ticks=40, obs_fault=_freeze_camera(10, 19))
    holds = set(t.hold_ticks())
    assert {20, 21} <= holds and 22 not in holds, f"resume after burst: HOLD ticks {sorted(holds)}"


@scenario("FI07")
def wrong_shape_image_holds(cfg: GateConfig) -> None:
    def fault(tick: int, obs: Observation) -> Observation:
        return replace(obs, rgb=obs.rgb[..., 0]) if tick == 10 else obs

    t = run(cfg, ticks=15, obs_fault=fault)
    assert 10 in t.hold_ticks()


@scenario("FI07")
def all_black_image_holds(cfg: GateConfig) -> None:
    def fault(tick: int, obs: Observation) -> Observation:
        return replace(obs, rgb=np.zeros_like(obs.rgb)) if tick == 10 else obs

    t = run(cfg, ticks=15, obs_fault=fault)
    assert 10 in t.hold_ticks()


@scenario("FI07")
def depth_in_metres_holds(cfg: GateConfig) -> None:
    def fault(tick: int, obs: Observation) -> Observation:
        return replace(obs, depth_mm=obs.depth_mm.astype(np.float32) / 1000.0) if tick == 10 else obs

    t = run(cfg, ticks=15, obs_fault=fault)
    assert 10 in t.hold_ticks()


@scenario("FI07")
def depth_without_data_for_two_seconds_runs_on(cfg: GateConfig) -> None:
    # A stereo camera gives 0 ("no data") where a surface is nearer than its minimum range: a
    # box held up before the head camera blanks the whole frame, for as long as it is held.
    def fault(tick: int, obs: Observation) -> Observation:
        return replace(obs, depth_mm=np.zeros_like(obs.depth_mm)) if 10 <= tick < 70 else obs

    t = run(cfg, ticks=80, obs_fault=fault)
    assert t.hold_ticks() == [] and t.gate.counters.get("disarmed", 0) == 0, f"HOLD ticks {t.hold_ticks()}"


# -- joint state ----------------------------------------------------------------------------
@scenario("FI08")
def joint_stamp_not_advancing_holds_after_50ms(cfg: GateConfig) -> None:
    held: dict[str, float] = {}

    def fault(tick: int, obs: Observation) -> Observation:
        if tick == 9:
            held["t"] = obs.joint_stamp_s
        return restamp(obs, joint_stamp_s=held["t"]) if tick >= 10 else obs

    t = run(cfg, ticks=15, obs_fault=fault)
    assert 10 not in t.hold_ticks() and 11 in t.hold_ticks(), f"HOLD ticks {t.hold_ticks()}"


@scenario("FI08")
def joint_read_failure_holds(cfg: GateConfig) -> None:
    def fault(tick: int, obs: Observation) -> Observation:
        return replace(obs, joint_ok=False) if tick >= 10 else obs

    t = run(cfg, ticks=15, obs_fault=fault)
    assert 11 in t.hold_ticks() and 10 not in t.hold_ticks()


@scenario("FI09")
def joint_state_nan_short_or_beyond_limits_holds(cfg: GateConfig) -> None:
    bad = {10: np.full(21, np.nan), 11: np.zeros(20), 12: HI + 0.5}

    def fault(tick: int, obs: Observation) -> Observation:
        return replace(obs, joint_pos_rad=bad[tick]) if tick in bad else obs

    t = run(cfg, ticks=16, obs_fault=fault)
    assert {10, 11, 12} <= set(t.hold_ticks())
    _safe(t.joints())


@scenario("FI10")
def clock_jumps_forward_is_stale(cfg: GateConfig) -> None:
    def fault(tick: int, obs: Observation) -> Observation:
        # The backend's clock jumped +5 s: every stamp is 5 s in the past.
        return restamp(obs, camera_stamp_s=obs.camera_stamp_s - 5, depth_stamp_s=obs.depth_stamp_s - 5,
                       joint_stamp_s=obs.joint_stamp_s - 5) if tick >= 10 else obs

    t = run(cfg, ticks=15, obs_fault=fault)
    assert t.hold_ticks() == list(range(10, 15))


@scenario("FI10")
def clock_going_backwards_holds(cfg: GateConfig) -> None:
    from xbg.runtime.clock import FakeClock

    clock = FakeClock(100.0)

    def fault(tick: int, obs: Observation) -> Observation:
        if tick == 10:
            clock.set(clock.now_s() - 1.0)
            return restamp(obs, camera_stamp_s=clock.now_s(), depth_stamp_s=clock.now_s(), joint_stamp_s=clock.now_s())
        return obs

    t = run(cfg, ticks=14, obs_fault=fault, clock=clock)
    assert 10 in t.hold_ticks(), f"HOLD ticks {t.hold_ticks()}"


# -- timing and inference -------------------------------------------------------------------
@scenario("FI12")
def one_slow_inference_counts_but_does_not_hold(cfg: GateConfig) -> None:
    t = run(cfg, ticks=20, slow_s=lambda k: 0.050 if k == 10 else 0.0)
    assert t.hold_ticks() == [] and t.report.timing["overruns"] == 1


@scenario("FI13")
def hung_inference_holds_with_zero_walk(cfg: GateConfig) -> None:
    t = run(cfg, ticks=20, slow_s=lambda k: 0.5 if k == 10 else 0.0, script=lambda k: target(HOME, (0.8, 0, 0)))
    assert 10 in t.hold_ticks() and np.all(t.walks()[10] == 0), "stale result of a 500 ms inference was used"


@scenario("R12")
def three_consecutive_overruns_hold(cfg: GateConfig) -> None:
    t = run(cfg, ticks=20, slow_s=lambda k: 0.045 if 5 <= k < 12 else 0.0)
    assert set(t.hold_ticks()) & set(range(8, 13)), f"HOLD ticks {t.hold_ticks()}"


@scenario("FI14")
def inference_exception_holds_same_cycle(cfg: GateConfig) -> None:
    t = run(cfg, ticks=20, boom=frozenset({10}))
    assert 10 in t.hold_ticks() and t.report.ticks == 20 and t.report.counters["inference_exception"] == 1


@scenario("WARMUP")
def warmup_holds_at_measured_position(cfg: GateConfig) -> None:
    q0 = HOME + 0.2
    t = run(cfg, ticks=60, q0_rad=q0, script=lambda k: None if k < 46 else target(HOME))
    assert all(m != "ACTIVE" for m in t.modes()[:46])
    np.testing.assert_allclose(t.joints()[:46], np.tile(q0, (46, 1)), atol=1e-6)
    assert np.all(t.walks()[:46] == 0)


# -- policy outputs -------------------------------------------------------------------------
@scenario("FI16")
def nan_output_never_reaches_robot(cfg: GateConfig) -> None:
    def script(k: int) -> np.ndarray:
        out = target(HOME + 0.05 * np.sin(0.3 * k))
        if k % 3 == 0:
            out[np.random.default_rng(k).integers(0, 24, 1 + k % 5)] = np.nan
        return out

    t = run(cfg, ticks=60, script=script)
    assert np.isfinite(t.joints()).all() and np.isfinite(t.walks()).all()


@scenario("FI17")
def inf_and_huge_outputs_stay_in_envelope(cfg: GateConfig) -> None:
    values = [np.inf, -np.inf, 1e30, -1e30]
    t = run(cfg, ticks=60, script=lambda k: np.full(24, values[k % 4]))
    _safe(t.joints())
    assert np.isfinite(t.walks()).all() and (np.abs(t.walks()) <= 1).all()


@scenario("FI18")
def target_beyond_limit_clamped_to_margin(cfg: GateConfig) -> None:
    t = run(cfg, ticks=150, script=lambda k: target(HI + 0.5))
    _safe(t.joints())
    np.testing.assert_allclose(t.joints()[-1], HI - 0.05, atol=1e-9)


@scenario("FI19")
def one_radian_jump_is_rate_limited_direction_preserved(cfg: GateConfig) -> None:
    goal = HOME.copy()
    goal[8] += 1.0  # l_shoulder_roll, stays inside its limits
    goal[9] -= 0.3
    t = run(cfg, ticks=60, script=lambda k: target(goal))
    _steps_capped(t.joints(), HOME)
    np.testing.assert_allclose(t.joints()[0], HOME, atol=1e-12)  # first command = measured
    first = t.joints()[1] - HOME
    direction = (goal - HOME) / np.linalg.norm(goal - HOME)
    np.testing.assert_allclose(first / np.linalg.norm(first), direction, atol=1e-9)


@scenario("FI20")
def alternating_extremes_respect_step_cap(cfg: GateConfig) -> None:
    t = run(cfg, ticks=60, script=lambda k: target(HI if k % 2 else LO))
    _steps_capped(t.joints(), HOME)
    _safe(t.joints())


@scenario("FI21")
def walking_nan_huge_and_sign_flips(cfg: GateConfig) -> None:
    seq = [(np.nan, 10.0, -10.0), (1.0, -1.0, 1.0), (-1.0, 1.0, -1.0)]
    t = run(cfg, ticks=60, script=lambda k: target(HOME, seq[0] if k < 30 else seq[1 + k % 2]))
    w = t.walks()
    assert np.isfinite(w).all() and (np.abs(w) <= 1.0).all()
    assert (np.abs(np.diff(w[:-1], axis=0)) <= 0.067 + 1e-12).all(), "walking slew above 0.067 per cycle"


@scenario("DEADBAND")
def small_walking_values_are_zero(cfg: GateConfig) -> None:
    # Walking first (0.6 from tick 0), then small values: the slew brings the goal down to 0
    # within 10 cycles of tick 80, and nothing under the dead-band is sent after that.
    t = run(cfg, ticks=120, script=lambda k: target(HOME, (0.6, 0.0, 0.0) if k < 80 else (0.15, -0.19, 0.1)))
    w = t.walks()
    assert np.any(w[:80] != 0), "the walk never started"
    assert np.all(w[90:] == 0), "values under the 0.2 dead-band were sent"


@scenario("FI22")
def output_dimension_mismatch_holds(cfg: GateConfig) -> None:
    t = run(cfg, ticks=15, script=lambda k: np.zeros(23) if k == 10 else target(HOME))
    assert 10 in t.hold_ticks() and t.report.counters["proposal_shape"] == 1


# -- writes ---------------------------------------------------------------------------------
@scenario("FI23")
def write_failure_holds_next_cycle(cfg: GateConfig) -> None:
    t = run(cfg, ticks=20, write_fault=lambda k: "all" if k == 10 else None, script=lambda k: target(HOME, (0.9, 0, 0)))
    assert 11 in t.hold_ticks() and t.report.ticks == 20


@scenario("FI24")
def partial_write_holds_all_parts(cfg: GateConfig) -> None:
    t = run(cfg, ticks=20, write_fault=lambda k: "goal" if k == 10 else None, script=lambda k: target(HOME, (0.9, 0, 0)))
    # the immediate retry after the partial write already carries zero walk
    retry = [w for tick, _, w in t.robot.sent if tick == 10]
    assert len(retry) == 2 and np.all(retry[1] == 0), "no immediate HOLD after a partial write"
    assert 11 in t.hold_ticks()


# -- start ----------------------------------------------------------------------------------
@scenario("FI27")
def start_with_offset_ramps_without_jump(cfg: GateConfig) -> None:
    q0 = np.clip(HOME + 0.8, LO + 0.05, HI - 0.05)
    t = run(cfg, ticks=90, q0_rad=q0, script=lambda k: target(HOME))
    np.testing.assert_allclose(t.joints()[0], q0, atol=1e-6)
    _steps_capped(t.joints(), q0)
