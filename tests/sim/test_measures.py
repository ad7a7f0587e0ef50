"""Continuous measures on hand-made logs (waves, handshakes, a walk in an idle scene): they
agree with the predicate that scores the same log, and they tell a wave too narrow from a wave
too slow."""

from __future__ import annotations

import numpy as np
import pytest

from xbg.sim.appearance import Appearance
from xbg.sim.measures import palm_reversals, palm_swing_m, trial_measures
from xbg.sim.predicates import score
from xbg.sim.scene import Scene, Segment
from xbg.sim.trial_log import TrialLog

FPS = 30.0
CUE_S, RAISE_S = 2.0, 3.0


def wave_log(*, amplitude_m: float, frequency_hz: float, n: int = 300) -> TrialLog:
    """A robot standing at the origin whose right palm rises at 3 s and swings sideways."""
    t = np.arange(n) / FPS
    palm = np.tile([[0.0, 0.1, 0.45], [0.0, -0.1, 0.45]], (n, 1, 1))
    up = t >= RAISE_S
    palm[up, 1, 2] = 0.95
    palm[up, 1, 1] = -0.1 + amplitude_m * np.sin(2 * np.pi * frequency_hz * (t[up] - RAISE_S))
    return TrialLog(
        time_s=t, base_pose=np.zeros((n, 3)), robot_palm=palm,
        robot_shoulder=np.tile([[0.0, 0.12, 0.8], [0.0, -0.12, 0.8]], (n, 1, 1)),
        human_xy=np.tile([2.0, 0.0], (n, 1)), human_heading=np.full(n, np.pi),
        human_palm=np.tile([[2.0, 0.2, 0.8], [2.0, -0.2, 0.8]], (n, 1, 1)), box_pos=np.tile([-4.5, -4.5, 0.07], (n, 1)),
        box_held=np.zeros(n, bool), box_on_robot=np.zeros(n, bool), box_on_floor=np.ones(n, bool),
        walk_goal=np.zeros((n, 3)), joint_pos_rad=np.zeros((n, 21)),
    )  # fmt: skip


def one_segment_scene(behaviour: str) -> Scene:
    """A 10 s scene of ``behaviour`` cued at ``CUE_S`` (the predicates read no position of it)."""
    seg = Segment(behaviour=behaviour, start_s=0.0, duration_s=10.0, start_xy_m=(2.0, 0.0), stand_xy_m=(2.0, 0.0),
                  approach_start_s=0.0, approach_s=1.0, cue_s=CUE_S)  # fmt: skip
    return Scene(behaviour=behaviour, seed=0, appearance=Appearance.sample(np.random.default_rng(0)), segments=(seg,),
                 passerby=None, duration_s=10.0)  # fmt: skip


@pytest.mark.parametrize(("amplitude_m", "frequency_hz", "reversals", "reason"), [
    (0.04, 0.6, 3, "ok"),  # 0.08 m peak to peak, a reversal every 0.83 s
    (0.015, 0.6, 3, "incomplete"),  # fast enough, too narrow (0.03 m)
    (0.06, 0.2, 1, "incomplete"),  # wide enough, too slow: one reversal in 3 s
])  # fmt: skip
def test_the_wave_measures_say_why_the_predicate_passed_or_failed(amplitude_m: float, frequency_hz: float,
                                                                  reversals: int, reason: str) -> None:  # fmt: skip
    log = wave_log(amplitude_m=amplitude_m, frequency_hz=frequency_hz)
    swing = palm_swing_m(log, from_s=CUE_S, to_s=10.0)
    # Judged on the 3 s after the raise: the swing's peak to peak over that span, not beyond it.
    tau = np.arange(0.0, 3.0, 1 / FPS)
    assert swing == pytest.approx(np.ptp(amplitude_m * np.sin(2 * np.pi * frequency_hz * tau)), rel=1e-6)
    assert palm_reversals(log, from_s=CUE_S, to_s=10.0) == reversals
    assert score(one_segment_scene("handwave"), log).reason == reason
    measures = trial_measures(one_segment_scene("handwave"), log)
    assert measures["palm_reversals"] == reversals and measures["palm_swing_m"] == round(swing, 4)


def test_no_raised_palm_has_no_swing_and_no_reversal() -> None:
    log = wave_log(amplitude_m=0.04, frequency_hz=0.6)
    assert palm_swing_m(log, from_s=CUE_S, to_s=RAISE_S - 0.1) == 0.0
    assert palm_reversals(log, from_s=CUE_S, to_s=RAISE_S - 0.1) == 0


@pytest.mark.parametrize(("gap_m", "hold_s", "reason"), [(0.03, 1.5, "ok"), (0.07, 1.5, "incomplete"), (0.03, 0.6, "incomplete")])
def test_the_handshake_gap_is_the_closest_the_palms_stayed_for_the_hold(gap_m: float, hold_s: float, reason: str) -> None:
    # The robot's right palm comes to gap_m of the person's at 3 s and stays hold_s, else 0.3 m off.
    log = wave_log(amplitude_m=0.0, frequency_hz=1.0)
    log.robot_palm[:, 1] = log.human_palm[:, 0] + [0.0, 0.0, 0.3]
    near = (log.time_s >= RAISE_S) & (log.time_s < RAISE_S + hold_s)
    log.robot_palm[near, 1] = log.human_palm[near, 0] + [gap_m, 0.0, 0.0]
    measures = trial_measures(one_segment_scene("handshake"), log)
    assert measures["handshake_gap_m"] == pytest.approx(gap_m if hold_s >= 1.0 else 0.3, abs=1e-4)
    assert score(one_segment_scene("handshake"), log).reason == reason


def test_walked_is_the_bases_path_in_a_quiet_scene() -> None:
    log = wave_log(amplitude_m=0.0, frequency_hz=1.0)
    assert trial_measures(one_segment_scene("idle"), log)["walked_m"] == 0.0
    # 0.2 m forward from 4 s, then 0.1 m back: 0.3 m walked, the walking goal applied meanwhile.
    t = log.time_s
    log.base_pose[:, 0] = np.interp(t, [4.0, 5.0, 6.0], [0.0, 0.2, 0.1])
    log.walk_goal[(t >= 4.0) & (t < 6.0), 0] = 0.5
    assert trial_measures(one_segment_scene("idle"), log)["walked_m"] == pytest.approx(0.3, abs=1e-3)
    assert score(one_segment_scene("idle"), log).reason == "false_trigger"
