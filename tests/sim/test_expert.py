"""The teleoperator expert succeeds through the 21 + 3 interface, scored by the predicates."""

from __future__ import annotations

import numpy as np
import pytest

from xbg.sim.env import SimEnv
from xbg.sim.expert import Expert, ExpertConfig
from xbg.sim.predicates import Outcome, score
from xbg.sim.scene import Scene
from xbg.spec.behaviours import BEHAVIOURS
from xbg.spec.limits import WALK_DEADBAND


def _run(env: SimEnv, scene: Scene) -> Outcome:
    env.reset(scene)
    expert = Expert(scene)
    for _ in range(scene.n_frames - 1):
        q, walk = expert.act(env)
        assert q.shape == (21,) and walk.shape == (3,)
        assert np.all(np.abs(walk) <= 1.0)
        env.step(q, walk)
    return score(scene, env.trial_log())


@pytest.mark.parametrize("behaviour", BEHAVIOURS)
def test_expert_succeeds(behaviour: str) -> None:
    env = SimEnv(render=False)  # scoring needs poses only: no rendering
    outcome = _run(env, Scene.sample(behaviour, 100))
    assert outcome.success, outcome
    assert 0.3 <= 1.0 * (Expert(Scene.sample(behaviour, 100)).delay_s) <= 0.7


@pytest.mark.slow
def test_expert_succeeds_in_sequence_scenes() -> None:
    # Seed 9 chains payload reception, walk with payload, walk, handshake: the box is taken
    # back, handed over again, carried and taken back again, then the robot walks and shakes hands.
    scene = Scene.sample("sequence", 9)
    assert [s.behaviour for s in scene.segments] == ["payload_reception", "walk_with_payload", "walk", "handshake"]
    outcome = _run(SimEnv(render=False), scene)
    assert outcome.success and len(outcome.segments) == 4, outcome


def test_doing_nothing_fails_every_interactive_behaviour() -> None:
    """The predicates are not trivially satisfied: a robot that stands still fails."""
    env = SimEnv(render=False)
    for behaviour in ("handshake", "payload_reception"):
        scene = Scene.sample(behaviour, 100)
        env.reset(scene)
        for _ in range(scene.n_frames - 1):
            env.step(env.q_ref, np.zeros(3))
        outcome = score(scene, env.trial_log())
        assert not outcome.success and outcome.reason in ("no_response", "dropped_payload"), (behaviour, outcome)


def test_gaze_depends_on_where_the_person_is_not_on_what_the_arms_do() -> None:
    # A gaze that follows the box or the hand would show the request to a learned policy only
    # through the operator's own head motion; the operator looks at the person throughout.
    env = SimEnv(render=False)
    scene = Scene.sample("payload_reception", 100)
    env.reset(scene)
    expert = Expert(scene)
    for _ in range(int(scene.segments[0].release_s * 30)):  # up to the hand-over
        env.step(*expert.act(env))
    gaze = {}
    for mode in ("rest", "receive", "shake"):
        probe = Expert(scene)
        probe._arm_mode = mode
        gaze[mode] = probe._gaze_ref(env, carrying=False)
    assert np.allclose(gaze["rest"], gaze["receive"]) and np.allclose(gaze["rest"], gaze["shake"])


def _neck_pitch_and_shoulder(env: SimEnv, scene: Scene, height: float) -> tuple[np.ndarray, np.ndarray, Expert]:
    """The operator's neck pitch and left shoulder pitch commands (T-1,) rad over ``scene``
    with ``carry_gaze_height=height``; the operator must succeed."""
    env.reset(scene)
    expert = Expert(scene, config=ExpertConfig(carry_gaze_height=height))
    pitch, shoulder = [], []
    for _ in range(scene.n_frames - 1):
        q, walk = expert.act(env)
        pitch.append(q[0])
        shoulder.append(q[expert.j["l_shoulder_pitch"]])
        env.step(q, walk)
    assert score(scene, env.trial_log()).success, (scene.segments[0].behaviour, height)
    return np.array(pitch), np.array(shoulder), expert


def test_the_operator_looks_lower_while_the_arms_hold_the_box() -> None:
    # The box shows at the bottom of the head camera; looking lower while carrying keeps it in
    # view. Before the release (the request included) the gaze is the same point of the person.
    env = SimEnv(render=False)
    scene = Scene.sample("walk_with_payload", 100)
    seg = scene.segments[0]
    (high, _, expert), (low, _, _) = (_neck_pitch_and_shoulder(env, scene, h) for h in (1.0, 0.7))
    t = np.arange(1, scene.n_frames) / 30.0  # each command is applied during the frame after it
    before = t <= seg.release_s + expert.delay_s
    walking = (t > seg.walk_start_s + 2.0) & (t < seg.walk_end_s)
    assert np.array_equal(high[before], low[before])
    assert np.all(low[walking] < high[walking] - 0.05), (high - low)[walking].min()


def test_after_a_take_back_the_gaze_rises_with_the_arms_not_at_the_grasp() -> None:
    # A gaze that rose when the person grasped the box, before the arms lowered, left a
    # policy that missed the rise looking low with its arms up, as when carrying, and it walked.
    env = SimEnv(render=False)
    scene = Scene.sample("payload_reception", 100)
    seg = scene.segments[0]
    (high, _, expert), (low, shoulder, _) = (_neck_pitch_and_shoulder(env, scene, h) for h in (1.0, 0.7))
    t = np.arange(1, scene.n_frames) / 30.0
    lowering = int(np.argmax((t > seg.takeback_s) & (shoulder > shoulder.min() + 0.02)))  # first frame the arms lower
    grasped = (t > seg.takeback_s + expert.delay_s + 0.5) & (t < t[lowering])
    assert grasped.sum() > 30  # the arms stay up for more than a second after the grasp
    assert np.all(low[grasped] < high[grasped] - 0.05), (high - low)[grasped].min()
    rested = t > t[lowering] + 2.0  # arms down for a while: the same gaze again
    assert rested.any() and np.allclose(low[rested], high[rested], atol=0.01), np.abs(low - high)[rested].max()


def test_expert_holds_still_until_a_policy_first_commands() -> None:
    # The runner holds the first measured pose until 16 steps exist (1.5 s) and its first
    # output is due (1 s later); the operator does too, so the demonstrations open the way
    # every closed-loop trial opens.
    env = SimEnv(render=False)
    scene = Scene.sample("handwave", 100)
    env.reset(scene)
    expert = Expert(scene)
    hold_frames = round(expert.config.warmup_hold_s * 30)
    assert hold_frames == 75
    moved = []
    for k in range(hold_frames + 15):
        q, walk = expert.act(env)
        moved.append(not (np.array_equal(q, expert.rest) and not walk.any()))
        env.step(q, walk)
    assert not any(moved[:hold_frames]) and all(moved[hold_frames:])


def test_glances_are_bounded_spaced_and_then_corrected() -> None:
    scene = Scene.sample("handshake", 7)
    expert = Expert(scene)
    cfg = expert.config
    assert expert.glances == Expert(scene).glances and expert.glances  # seeded, and present
    ends = cfg.warmup_hold_s
    for start_s, end_s, pitch, yaw in expert.glances:
        assert start_s > ends and end_s <= start_s + cfg.glance_s[1] and start_s < scene.duration_s
        assert cfg.glance_rad[0] <= abs(yaw) <= cfg.glance_rad[1]
        assert cfg.glance_rad[0] / 2 <= abs(pitch) <= cfg.glance_rad[1] / 2
        ends = end_s
    # With the world frozen, the gaze leaves the person during a glance and returns after it.
    env = SimEnv(render=False)
    env.reset(scene)
    # A glance followed by 1.5 s (5 gaze time constants) without one.
    starts = [g[0] for g in expert.glances[1:]] + [np.inf]
    _, end_s, _, yaw = next(g for g, nxt in zip(expert.glances, starts, strict=True) if nxt > g[1] + 1.5)
    steady = Expert(scene, config=ExpertConfig(glance_rate_hz=0.0))
    gaps = []
    for k in range(int((end_s + 1.5) * 30)):
        env.time_s = k / 30
        gaps.append(expert._gaze_ref(env, carrying=False)[2] - steady._gaze_ref(env, carrying=False)[2])
    during, after = gaps[int(end_s * 30) - 1], gaps[-1]
    assert abs(during) > 0.5 * abs(yaw) and np.sign(during) == np.sign(yaw)
    assert abs(after) < 0.01


def test_the_operator_does_not_glance_while_it_follows_but_keeps_its_other_glances() -> None:
    # A glance while following outweighs the bearing the neck follows, and networks under-turned.
    before, after = 0, 0
    for seed in range(100, 106):
        scene = Scene.sample("walk", seed)
        seg = scene.segments[0]
        glances = Expert(scene).glances
        assert not [g for g in glances if g[0] < seg.walk_end_s and g[1] > seg.walk_start_s], seed
        before += sum(g[1] <= seg.walk_start_s for g in glances)
        after += sum(g[0] >= seg.walk_end_s for g in glances)
    assert before >= 2 and after >= 2, (before, after)


def test_a_lapse_freezes_the_move_which_then_resumes_to_its_goal() -> None:
    env = SimEnv(render=False)
    scene = Scene.sample("handwave", 100)
    env.reset(scene)
    expert = Expert(scene)
    onset_s = scene.segments[0].cue_s + expert.delay_s
    expert.lapses = [(onset_s + 0.3, onset_s + 0.8)]  # half-way up the raise
    pitch = expert.j["r_shoulder_pitch"]
    refs = {}
    while env.time_s < onset_s + 0.8 + expert.config.move_s + 0.2:
        q, walk = expert.act(env)
        refs[round((env.time_s + 1 / 30) * 30)] = q[pitch]
        env.step(q, walk)
    frozen = [refs[k] for k in range(round((onset_s + 0.3) * 30) + 1, round((onset_s + 0.8) * 30))]
    assert np.ptp(frozen) == 0.0 and -np.deg2rad(60) + 0.1 < frozen[0] < expert.rest[pitch] - 0.1
    assert refs[max(refs)] == pytest.approx(-np.deg2rad(60))


@pytest.mark.parametrize("behaviour", ["handwave", "walk"])
def test_expert_moves_no_faster_than_the_gate_lets_a_policy(behaviour: str) -> None:
    # A demonstration faster than the gate's step cap or walking slew is one the gated policy
    # cannot reproduce.
    from xbg.runtime.gate import GateConfig
    from xbg.spec.robot import ICUB_SIM

    gate = GateConfig()
    env = SimEnv(render=False)
    scene = Scene.sample(behaviour, 100)
    env.reset(scene)
    expert = Expert(scene)
    cap = gate.vel_fraction * np.asarray(ICUB_SIM.vel_max_rad_s) * gate.dt_s
    last_q, last_walk, biggest_walk = expert.rest, np.zeros(3), 0.0
    for _ in range(scene.n_frames - 1):
        q, walk = expert.act(env)
        assert np.all(np.abs(q - last_q) <= cap + 1e-12)
        assert np.all(np.abs(walk - last_walk) <= gate.walk_slew_per_cycle + 1e-12)
        biggest_walk = max(biggest_walk, float(np.abs(walk).max()))
        last_q, last_walk = q, walk
        env.step(q, walk)
    assert score(scene, env.trial_log()).success
    assert (biggest_walk > 0.5) == (behaviour == "walk")


def test_the_wave_keeps_most_of_its_swing_under_the_step_cap() -> None:
    # A wave the step cap flattens leaves a policy that reproduces only part of it below the
    # predicate's 5 cm side to side (observed at 1.2 Hz: +-10 deg left of the 25 deg swing).
    from xbg.spec.behaviours import WAVE
    from xbg.spec.robot import ICUB_SIM

    env = SimEnv(render=False)
    scene = Scene.sample("handwave", 100)
    env.reset(scene)
    expert = Expert(scene)
    yaw = ICUB_SIM.joint_names.index("r_shoulder_yaw")
    sent = []
    for _ in range(scene.n_frames - 1):
        q, walk = expert.act(env)
        sent.append(q[yaw])
        env.step(q, walk)
    assert np.ptp(sent) >= 1.5 * np.deg2rad(WAVE.yaw_amplitude_deg)


def test_the_default_wave_leaves_headroom_under_the_cap_and_swings_past_the_predicate() -> None:
    # The earlier wave (25 deg at 0.6 Hz) asked 94 deg/s of a joint the cap holds to 60 and ran
    # at the cap; the default (17 deg at 0.45 Hz) peaks at 80 % of it, so a gated policy that
    # lags can catch up, and the palm swings well past the predicate's 0.05 m.
    from xbg.sim.measures import palm_swing_m
    from xbg.spec.limits import step_cap_rad
    from xbg.spec.robot import ICUB_SIM

    yaw = ICUB_SIM.joint_names.index("r_shoulder_yaw")
    cap = step_cap_rad(ICUB_SIM.vel_max_rad_s)[yaw]
    scene = Scene.sample("handwave", 100)
    steps, swings = {}, {}
    for name, config in (("earlier", ExpertConfig(wave_yaw_amplitude_deg=25.0, wave_frequency_hz=0.6,
                                                  lapse_restarts_move=True)),
                         ("default", ExpertConfig())):  # fmt: skip
        env = SimEnv(render=False)
        env.reset(scene)
        expert = Expert(scene, config=config)
        sent = []
        for _ in range(scene.n_frames - 1):
            q, walk = expert.act(env)
            sent.append(q[yaw])
            env.step(q, walk)
        # the full swing: from the end of its amplitude's ramp, 0.9 s into the move (the ramp
        # itself, over which the raise and the swing add, peaks higher)
        swing_from = round((scene.segments[0].cue_s + expert.delay_s + 0.9) * 30)
        steps[name] = float(np.abs(np.diff(sent[swing_from:])).max())
        log = env.trial_log()
        assert score(scene, log).success, name
        seg = scene.segments[0]
        swings[name] = palm_swing_m(log, from_s=seg.cue_s, to_s=seg.end_s)
    assert steps["earlier"] >= cap - 1e-9  # at the cap
    assert steps["default"] <= 0.81 * cap
    assert swings["default"] >= 1.5 * 0.05, swings


def test_an_expert_taking_over_steps_from_the_robot_and_still_answers_in_time() -> None:
    from xbg.runtime.gate import GateConfig
    from xbg.spec.robot import ICUB_SIM

    env = SimEnv(render=False)
    scene = Scene.sample("handwave", 100)
    obs = env.reset(scene)
    expert = Expert(scene)
    # Another driver holds the rest pose, glancing 0.2 rad aside, until 1 s after the cue.
    held = expert.rest.copy()
    held[expert.j["neck_yaw"]] = 0.2
    while env.time_s < scene.segments[0].cue_s + 1.0:
        obs = env.step(held, np.zeros(3))
    expert.take_over(obs.joint_pos_rad, obs.walk_goal)
    cap = GateConfig().vel_fraction * np.asarray(ICUB_SIM.vel_max_rad_s) / 30.0
    q, walk = expert.act(env)
    assert np.all(np.abs(q - obs.joint_pos_rad) <= cap + 1e-9) and np.all(walk == obs.walk_goal)
    for _ in range(scene.n_frames - 1 - round(env.time_s * 30)):
        env.step(q, walk)
        q, walk = expert.act(env)
    assert score(scene, env.trial_log()).success


def test_the_operator_turns_smoothly_through_small_bearings_and_keeps_the_person_ahead() -> None:
    # Behind the runtime's dead-band (0.2), the operator turned only in pulses once the bearing
    # passed 7.6 deg: most walking frames recorded no turn, and policies learned a turn rate
    # under the dead-band for any bearing. With a joypad its small turns reach the robot.
    env = SimEnv(render=False)
    scene = Scene.sample("walk", 101)
    seg = scene.segments[0]
    env.reset(scene)
    expert = Expert(scene)
    for _ in range(scene.n_frames - 1):
        env.step(*expert.act(env))
    log = env.trial_log()
    assert score(scene, log).success
    walking = log.window(seg.walk_start_s + 3.0, seg.walk_end_s) & (log.walk_goal[:, 0] > 0)
    yaw = np.abs(log.walk_goal[walking, 1])
    assert np.mean((yaw > 0.0) & (yaw < WALK_DEADBAND)) > 0.5, np.percentile(yaw, [10, 50, 90])
    rel = log.human_xy - log.base_pose[:, :2]
    bearing = (np.arctan2(rel[:, 1], rel[:, 0]) - log.base_pose[:, 2] + np.pi) % (2 * np.pi) - np.pi
    assert np.abs(bearing[walking]).max() < np.deg2rad(6.0), np.rad2deg(np.abs(bearing[walking]).max())


def test_the_persons_pace_sets_the_operator_off_sooner_and_a_lower_gain_keeps_its_distance() -> None:
    # Handing over a box at 0.6 m, an operator who follows on distance alone sets off only
    # once the person is past 0.9 m (measured: 2.1-2.5 s after they turn, of the predicate's
    # 3 s), and a policy that imitates it answers late. Adding the person's pace away from
    # the robot sets it off sooner. With the same distance gain it then follows nearer (the
    # distances where it sets off and where it settles are (pace - the dead-zone speed) / gain apart);
    # the default's lower gain and longer follow distance bring it no nearer than that.
    from xbg.sim.predicates import FOLLOW_RANGE_M, RESPONSE_DEADLINE_S

    # The follow law alone: none of them lets the person get ahead (catch_up_fraction 0).
    configs = {
        "distance": ExpertConfig(follow_feedforward=0.0, follow_gain_per_s=0.9, follow_m=0.9, catch_up_fraction=0.0),
        "pace": ExpertConfig(follow_feedforward=0.5, follow_gain_per_s=0.9, follow_m=0.9, catch_up_fraction=0.0),
        "default: full pace, low gain": ExpertConfig(catch_up_fraction=0.0),
    }
    env = SimEnv(render=False)
    scene = Scene.sample("walk_with_payload", 100)
    seg = scene.segments[0]
    response, nearest = {}, {}
    for name, config in configs.items():
        env.reset(scene)
        expert = Expert(scene, config=config)
        for _ in range(scene.n_frames - 1):
            env.step(*expert.act(env))
        log = env.trial_log()
        outcome = score(scene, log)
        assert outcome.success, (name, outcome)
        response[name] = outcome.response_time_s
        judged = log.window(seg.walk_start_s + RESPONSE_DEADLINE_S, seg.walk_end_s + 1.0)
        nearest[name] = np.linalg.norm(log.human_xy - log.base_pose[:, :2], axis=1)[judged].min()
    assert response["distance"] > 2.0, response
    assert max(response["pace"], response["default: full pace, low gain"]) < response["distance"] - 0.4, response
    assert FOLLOW_RANGE_M[0] + 0.05 <= nearest["pace"] < nearest["distance"] - 0.05, nearest
    assert nearest["default: full pace, low gain"] >= nearest["pace"], nearest


def test_a_pause_in_following_lets_the_person_get_ahead_then_the_operator_catches_up() -> None:
    # Without pauses no demonstration showed a walking person past 1.8 m; networks that set
    # off late met that state and stopped.
    from xbg.sim.predicates import FOLLOW_RANGE_M

    env = SimEnv(render=False)
    scene = Scene.sample("walk", 101)
    seg = scene.segments[0]
    env.reset(scene)
    expert = Expert(scene, config=ExpertConfig(catch_up_fraction=1.0, catch_up_from_m=(1.7, 2.0)))
    ((start_s, resume_m),) = expert.pauses.values()
    assert seg.walk_start_s + 1.0 < start_s < seg.walk_end_s - 3.0 and 1.7 <= resume_m <= 2.0
    forward, dist_m = [], []  # the command chosen at each frame, and the distance it saw
    for _ in range(scene.n_frames - 1):
        q, walk = expert.act(env)
        forward.append(walk[0])
        dist_m.append(float(np.linalg.norm(env.human.xy - env.robot_pose[:2])))
        env.step(q, walk)
    begin = int(np.ceil(start_s * 30)) - 1  # the first command applied after the pause starts
    resume = begin + int(np.argmax(np.array(dist_m[begin:]) >= resume_m))
    assert resume - begin > 30 and max(forward[begin + 15 : resume]) == 0.0  # let go, slewed to 0
    assert max(forward[resume : resume + 30]) > 0.5  # then catches up
    log = env.trial_log()
    assert score(scene, log).success
    walked = log.window(seg.walk_start_s, seg.walk_end_s)
    assert 1.9 < np.linalg.norm(log.human_xy - log.base_pose[:, :2], axis=1)[walked].max() < FOLLOW_RANGE_M[1]
    # Its own draws: glances and lapses as without it; no pauses when off or off a walk.
    steady = Expert(scene, config=ExpertConfig(catch_up_fraction=0.0))
    assert (expert.glances, expert.lapses) == (steady.glances, steady.lapses) and not steady.pauses
    assert not Expert(Scene.sample("handshake", 7), config=ExpertConfig(catch_up_fraction=1.0)).pauses
    # The default pauses about half the walks, resuming at 1.5-1.7 m.
    pauses = [Expert(Scene.sample("walk", s)).pauses for s in range(100, 120)]
    assert 5 <= sum(map(bool, pauses)) <= 15
    assert all(1.5 <= resume_m <= 1.7 for p in pauses for _, resume_m in p.values())


def test_without_restarts_a_lapse_delays_the_wave_by_its_length_and_nothing_else() -> None:
    # lapse_restarts_move=False: the arms carry on from where they froze, so after the lapse the
    # wave is the one without it, late by the lapse's frames (no new ramp, no phase reset).
    scene = Scene.sample("handwave", 100)
    config = ExpertConfig(lapse_restarts_move=False)
    yaws = []
    for lapses in ([], "one"):
        env = SimEnv(render=False)
        env.reset(scene)
        expert = Expert(scene, config=config)
        onset_s = scene.segments[0].cue_s + expert.delay_s
        expert.lapses = [] if lapses == [] else [(onset_s + 1.5, onset_s + 2.0)]  # mid-swing
        sent = []
        while env.time_s < onset_s + 4.0:
            q, walk = expert.act(env)
            sent.append(q[expert.j["r_shoulder_yaw"]])
            env.step(q, walk)
        yaws.append(np.array(sent))
    steady, lapsed = yaws
    frozen = int(np.sum(np.diff(lapsed) == 0.0) - np.sum(np.diff(steady) == 0.0))
    assert 14 <= frozen <= 16  # the 0.5 s lapse froze the arm for its 15 frames
    start = round((onset_s + 2.0) * 30) + 2
    end = min(len(lapsed), round((scene.segments[0].cue_s + scene.segments[0].gesture_s + expert.delay_s) * 30) - 2)
    assert end - start > 30  # a second of the wave after the lapse, before the wave's scheduled end
    assert np.allclose(lapsed[start:end], steady[start - frozen : end - frozen], atol=1e-9)
    assert config == ExpertConfig()  # the default carries on
