"""The simulated HRI world: iCub, a scripted human partner, a payload, a teleoperator expert.

MuJoCo (>= 4.0, headless with ``MUJOCO_GL=egl``) with icub-models' ``iCubGazeboV2_7`` and
dm_control's CMU humanoid. This package is the simulator's stable API, used by
``xbg sim generate``, the runtime's sim backend and ``xbg eval``:

* ``Scene.sample(behaviour, seed, appearance="train"|"heldout")`` -> a frozen scene (one
  behaviour of ``xbg.spec.behaviours.BEHAVIOURS``, or ``"sequence"``: 4 distinct behaviours chained
  in one episode for behaviour blending). ``EPISODE_S[behaviour]`` is the nominal episode
  length; ``scene.duration_s`` / ``scene.n_frames`` the actual one.
* ``SimEnv(scene=None, *, image_size=TIMING.image_size, render=True)``: ``reset(scene) -> SimObservation``,
  ``step(joint_ref_rad (21,), walk_goal (3,)) -> SimObservation`` advancing 1/30 s,
  ``trial_log() -> TrialLog``, ``sim_state() -> (qpos, qvel)``, ``robot_pose``, ``close()``.
* ``SimObservation``: ``time_s``, ``rgb`` uint8 (S, S, 3) RGB, ``depth_mm`` uint16 (S, S),
  ``joint_pos_rad`` (21,), ``motor_current`` (8,) low-passed (A), ``walk_goal`` (3,) as
  applied (the joypad's or the gate's, clipped to [-1, 1]), ``behaviour`` / ``behaviour_id`` of the current segment.
* ``score(scene, log) -> Outcome(success, reason, response_time_s, segments, detail)``; reasons
  are ``REASONS``, ``detail`` says why a trial failed in the predicate's numbers.
* ``Expert(scene).act(env) -> (joint_ref_rad (21,), walk_goal (3,))``: the scripted operator.
* ``GenerateConfig`` + ``generate(config)``: demonstrations into a dataset.
"""

from xbg.sim.env import SimEnv, SimObservation, rest_pose_rad
from xbg.sim.expert import Expert
from xbg.sim.predicates import REASONS, Outcome, score
from xbg.sim.scene import EPISODE_S, Scene, Segment
from xbg.sim.trial_log import TrialLog

__all__ = [
    "EPISODE_S",
    "Expert",
    "Outcome",
    "REASONS",
    "Scene",
    "Segment",
    "SimEnv",
    "SimObservation",
    "TrialLog",
    "rest_pose_rad",
    "score",
]
