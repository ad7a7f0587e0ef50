"""Branch labels: the operator's answer from a state a policy left, without touching that state."""

from __future__ import annotations

import numpy as np
import pytest

from xbg.sim.branch import label_state, labelling_operator, operator_label
from xbg.sim.env import SimEnv
from xbg.sim.expert import Expert
from xbg.sim.predicates import score
from xbg.sim.scene import Scene

STEPS, STRIDE = 10, 3


class _NoRendering:
    def render(self, data: object) -> None:
        raise AssertionError("a branch rendered a frame")


def _driven_off_the_data(behaviour: str, seed: int, until_s: float) -> tuple[SimEnv, Expert]:
    """A world another driver (holding the rest pose, the head turned 0.2 rad aside) brought to
    ``until_s``, and the labelling operator that stood by and watched."""
    scene = Scene.sample(behaviour, seed)
    env = SimEnv(render=False)
    env.reset(scene)
    operator = Expert(scene, config=labelling_operator())
    held = operator.rest.copy()
    held[operator.j["neck_yaw"]] = 0.2
    while env.time_s < until_s:
        operator.observe(env)
        env.step(held, np.zeros(3))
    operator.observe(env)
    return env, operator


@pytest.mark.parametrize("behaviour", ["handwave", "walk"])
def test_a_branch_label_is_what_the_operator_records_when_it_takes_over_itself(behaviour: str) -> None:
    scene = Scene.sample(behaviour, 7)
    env, operator = _driven_off_the_data(behaviour, 7, scene.segments[0].cue_s + 1.5)
    qpos, qvel = env.sim_state()
    time_s, human_xy, goal = env.time_s, env.human.xy.copy(), env.walking.applied_goal.copy()
    env.render_enabled, env._cameras = True, {scene.appearance.human_scale: _NoRendering()}  # a render would raise
    label = operator_label(env, operator, steps=STEPS, stride=STRIDE)
    env.render_enabled, env._cameras = False, {}

    # The world the policy drives is exactly as it was.
    after_qpos, after_qvel = env.sim_state()
    assert np.array_equal(after_qpos, qpos) and np.array_equal(after_qvel, qvel)
    assert env.time_s == time_s and np.array_equal(env.human.xy, human_xy) and np.array_equal(env.walking.applied_goal, goal)

    # The operator taking over in that world itself records the label bit for bit.
    assert env.data is not None
    operator.take_over(env.data.qpos[env.q_adr], env.walking.applied_goal, env.data.qvel[env.dof_adr])
    recorded = []
    for frame in range(1, STEPS * STRIDE + 1):
        env.step(*operator.act(env))
        if frame % STRIDE == 0:
            recorded.append(label_state(env))
    assert label.shape == (STEPS, 24) and label.dtype == np.float32
    assert np.array_equal(label, np.stack(recorded))
    assert np.abs(label[-1] - label[0]).max() > 0.05  # the operator moves within the horizon: not a held pose


def test_taking_over_a_wave_continues_the_swing_in_its_phase() -> None:
    # The operator's own wave, taken over by a copy mid-swing: the copy's swing neither
    # restarts from the raised pose nor shrinks.
    scene = Scene.sample("handwave", 7)
    env = SimEnv(render=False)
    env.reset(scene)
    operator = Expert(scene, config=labelling_operator())
    yaw = operator.j["r_shoulder_yaw"]
    onset_s = scene.segments[0].cue_s + operator.delay_s
    while env.time_s < onset_s + 2.0:
        env.step(*operator.act(env))
    label = operator_label(env, operator, steps=STEPS, stride=STRIDE)
    own = []
    for frame in range(1, STEPS * STRIDE + 1):
        env.step(*operator.act(env))
        if frame % STRIDE == 0:
            own.append(label_state(env)[yaw])
    assert np.ptp(label[:, yaw]) > 0.5 * np.ptp(own)
    assert np.abs(label[:, yaw] - np.array(own)).max() < 0.15  # rad: in phase with the swing it continues


def test_an_operator_taking_over_from_its_labels_succeeds() -> None:
    # Labels from the state another driver left are ones that end in a success: the operator
    # taking over there (as every label does) still answers within the predicates.
    scene = Scene.sample("handwave", 7)
    env, operator = _driven_off_the_data("handwave", 7, scene.segments[0].cue_s + 0.8)
    assert env.data is not None
    operator.take_over(env.data.qpos[env.q_adr], env.walking.applied_goal, env.data.qvel[env.dof_adr])
    while env.frame < scene.n_frames - 1:
        env.step(*operator.act(env))
    assert score(scene, env.trial_log()).success


def test_the_labelling_operator_has_no_lapses_glances_or_pauses() -> None:
    expert = Expert(Scene.sample("walk", 3), config=labelling_operator())
    assert expert.lapses == [] and expert.glances == [] and expert.pauses == {}
