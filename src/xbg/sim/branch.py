"""Branch labels: what the scripted operator would do next, from the state a policy left.

On-policy relabelling (DAgger with the simulator's operator as the expert) needs, at a frame
the policy reached, the operator's answer: ``operator_label`` copies the world
(``SimEnv.branch``) and the standing-by operator (an ``Expert`` kept current with
``observe``), lets the copy ``take_over`` from the robot's measured pose and velocity, drives
it unrendered for ``steps * stride`` frames, and returns its states every ``stride`` frames:
the target of a training window ending at that frame. The world the policy drives is not
touched, so the policy carries on from exactly where it was.

The operator's timeline from an arbitrary state: its reaction delay, glances and lapses are
functions of the scene seed and the time, so a copy continues them as they were; the person's
perceived speed is what ``observe`` kept; the arms blend from the robot's pose into the
scene's move within ``expert.TAKEOVER_BLEND_S`` and a wave continues in the phase of
the arm's swing. Labels come from ``labelling_operator``: without lapses, glances and
pauses in following, which demonstrations show so that recoveries appear in the data, and
which branch labels need not: every branch starts from a state the policy itself reached.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from xbg.sim.env import SimEnv
from xbg.sim.expert import Expert, ExpertConfig


def labelling_operator(config: ExpertConfig | None = None) -> ExpertConfig:
    """``config`` (None: the default operator) without lapses, glances and pauses in following."""
    return dataclasses.replace(config or ExpertConfig(), lapse_rate_hz=0.0, glance_rate_hz=0.0, catch_up_fraction=0.0)


def label_state(env: SimEnv) -> np.ndarray:
    """(J + 3,) float32: the training target's quantities now, ``[joint_pos_rad (J), walk_goal
    as applied (3)]``, as a demonstration records them."""
    assert env.data is not None
    return np.concatenate([env.data.qpos[env.q_adr], env.walking.applied_goal]).astype(np.float32)


def operator_label(env: SimEnv, standing_by: Expert, *, steps: int, stride: int) -> np.ndarray:
    """(steps, J + 3) float32: the states ``stride, 2 stride, ..., steps * stride`` frames after
    now had the operator taken over at this frame (``label_state`` of each).

    ``standing_by`` is the operator that has ``observe``-d the scene so far (copied, not
    changed); ``env`` is copied (``SimEnv.branch``) and left exactly as it was.
    """
    if steps < 1 or stride < 1:
        raise ValueError(f"need steps >= 1 and stride >= 1, got {steps}, {stride}")
    world = env.branch()
    operator = standing_by.branch()
    assert world.data is not None
    operator.take_over(world.data.qpos[world.q_adr], world.walking.applied_goal, world.data.qvel[world.dof_adr])
    label = np.empty((steps, env.spec.n_joints + 3), np.float32)
    for frame in range(1, steps * stride + 1):
        world.step(*operator.act(world))
        if frame % stride == 0:
            label[frame // stride - 1] = label_state(world)
    return label


__all__ = ["label_state", "labelling_operator", "operator_label"]
