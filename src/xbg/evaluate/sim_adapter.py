"""The simulator bound to the evaluator's ``Simulation`` protocol, and the scripted oracle.

This is the only module of ``xbg.evaluate`` that imports ``xbg.sim``: scenes come from
``Scene.sample``, the world from ``SimEnv`` (driven by the runtime's ``SimBackend``), scores
from the simulator's success predicates applied to the env's ``TrialLog``, and the oracle is
the simulator's teleoperator ``Expert``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from xbg.evaluate.offline import target_groups
from xbg.evaluate.trial import SUCCESS
from xbg.runtime.clock import Clock
from xbg.spec.control import RunnerFrame
from xbg.spec.robot import RobotSpec
from xbg.spec.timing import TIMING


@dataclass(frozen=True, kw_only=True)
class TrialOutcome:
    """A predicate's outcome in the evaluator's vocabulary (the simulator says "ok" for success)."""

    success: bool
    reason: str
    response_time_s: float | None
    detail: str = ""  # the predicate's account of a failure
    measures: dict[str, float] = field(default_factory=dict)  # xbg.sim.measures.trial_measures


@dataclass(frozen=True, kw_only=True)
class SegmentOutcome(TrialOutcome):
    """One interaction of a chained scene, with what the robot was doing when it was asked.

    ``arms_from_rest_rad`` is the largest |arm joint - rest| at the cue (a pose held over
    from the interaction before shows here); ``walking_fraction`` the share of the segment's
    frames with a non-zero walking goal.
    """

    start_s: float
    cue_s: float
    arms_from_rest_rad: float
    walking_fraction: float


def _outcome(sim_outcome: Any) -> TrialOutcome:
    reason = SUCCESS if sim_outcome.reason == "ok" else str(sim_outcome.reason)
    return TrialOutcome(success=bool(sim_outcome.success), reason=reason, response_time_s=sim_outcome.response_time_s,
                        detail=str(sim_outcome.detail))


class SimAdapter:
    """``Simulation`` over one reusable ``SimEnv`` (compiled models and cameras are cached).

    ``image_size`` is the rendered head-camera size and ``depth_model`` its depth (a
    ``xbg.sim.depth_model.DEPTH_MODELS`` name); use those the training demonstrations were
    generated with, so the policy sees the same pixels.
    """

    def __init__(self, spec: RobotSpec, *, image_size: int = TIMING.image_size, render: bool = True,
                 depth_model: str = "exact") -> None:  # fmt: skip
        from xbg.sim.depth_model import depth_sensor
        from xbg.sim.env import SimEnv

        self.spec = spec
        self._env = SimEnv(image_size=image_size, render=render, spec=spec, depth=depth_sensor(depth_model))
        self._scene: Any = None

    @property
    def env(self) -> Any:
        return self._env

    def scene(self, behaviour: str, seed: int, appearance: str) -> Any:
        from xbg.sim.scene import Scene

        return Scene.sample(behaviour, seed, appearance)  # type: ignore[arg-type]

    def duration_s(self, scene: Any) -> float:
        return float(scene.duration_s)

    def cue_s(self, scene: Any) -> float:
        return float(scene.segments[0].cue_s)

    @property
    def current_scene(self) -> Any:
        return self._scene

    def backend(self, scene: Any, *, clock: Clock) -> Any:
        """A ``SimBackend`` over this adapter's env, reset to ``scene`` (closing it is the adapter's job)."""
        from xbg.runtime.sim_backend import SimBackend

        self._scene = scene
        return SimBackend(self._env, scene, clock=clock)

    def score(self) -> TrialOutcome:
        from xbg.sim.measures import trial_measures
        from xbg.sim.predicates import score

        log = self._env.trial_log()
        return replace(_outcome(score(self._scene, log)), measures=trial_measures(self._scene, log))

    # -- blending ----------------------------------------------------------------------------
    def blend_scene(self, behaviours: Sequence[str], seed: int, appearance: str) -> Any:
        """A scene of exactly ``behaviours`` chained without resets (``Scene.chain``)."""
        from xbg.sim.scene import Scene

        return Scene.chain(behaviours, seed, appearance)  # type: ignore[arg-type]

    def score_segments(self) -> list[SegmentOutcome]:
        """One outcome per segment (interaction) of the scene run since the last reset."""
        from xbg.sim.env import rest_pose_rad
        from xbg.sim.predicates import score

        log = self._env.trial_log()
        outcome = score(self._scene, log)
        arms = target_groups(self.spec)["arms"]  # joint indices: the target starts with the joints
        rest = rest_pose_rad(self.spec)[arms]
        results = []
        for seg, o in zip(self._scene.segments, outcome.segments or (outcome,), strict=True):
            cue = int(np.argmin(np.abs(log.time_s - seg.cue_s)))
            walking = np.abs(log.walk_goal[log.window(seg.start_s, seg.end_s)]).max(axis=1) > 0.0
            results.append(SegmentOutcome(
                **vars(_outcome(o)), start_s=float(seg.start_s), cue_s=float(seg.cue_s),
                arms_from_rest_rad=float(np.abs(log.joint_pos_rad[cue, arms] - rest).max()),
                walking_fraction=float(walking.mean()),
            ))  # fmt: skip
        return results

    def operator_gap(self, scene: Any, *, every_frames: int) -> OperatorGap:
        """The scripted operator standing by in a trial of ``scene`` (call before ``backend``)."""
        return OperatorGap(self, scene, every_frames=every_frames)

    def close(self) -> None:
        self._env.close()


class OperatorGap:
    """How far a policy goes from what the scripted operator would have done, in one trial.

    The operator (``labelling_operator``: without lapses, glances or pauses, as relabelling
    labels) observes every frame the policy meets; at every ``every_frames``-th frame it
    labels the next second from the state the policy left (``xbg.sim.branch.operator_label``,
    unrendered, the world untouched), exactly as ``xbg sim relabel`` labels its episodes.
    ``measures`` is ``xbg.evaluate.relabel.label_gap`` over the trial: ``operator_gap_arms_rad``,
    the mean over labelled frames of the RMS over the arm joints of (the robot's state 1 s
    later - the label), and ``operator_gap_walk_forward``, the same for the forward walking
    value (absolute). Costs one unrendered second of physics per label.
    """

    def __init__(self, sim: SimAdapter, scene: Any, *, every_frames: int) -> None:
        from xbg.evaluate.rollout import n_steps
        from xbg.sim.branch import labelling_operator
        from xbg.sim.expert import Expert

        if every_frames < 1:
            raise ValueError(f"every_frames must be >= 1, got {every_frames}")
        self._env = sim.env
        self._operator = Expert(scene, config=labelling_operator(), spec=sim.spec)
        self.every_frames = every_frames
        self.steps, self.stride = TIMING.lookahead_steps, TIMING.stride_frames
        self._last_labelled = n_steps(sim, scene) - self.steps * self.stride  # a label stays inside the trial
        self._states: list[np.ndarray] = []
        self._at: list[bool] = []
        self._labels: list[np.ndarray] = []

    def observe(self) -> None:
        """The frame the loop just read (call once per tick that read one)."""
        from xbg.sim.branch import label_state, operator_label

        env = self._env
        self._operator.observe(env)
        at = env.frame % self.every_frames == 0 and env.frame <= self._last_labelled
        state = label_state(env)
        # Only the label's last row (1 s ahead) enters the gap.
        label = operator_label(env, self._operator, steps=self.steps, stride=self.stride)[-1] if at else np.zeros_like(state)
        self._states.append(state)
        self._at.append(at)
        self._labels.append(label)

    def measures(self) -> dict[str, float]:
        """The trial's gaps (none when no label's second fitted in the trial)."""
        from xbg.evaluate.relabel import label_gap

        # One label row per frame, a whole second (steps * stride frames) ahead.
        gap = label_gap(np.stack(self._states), np.array(self._at), np.stack(self._labels)[:, None],
                        stride=self.steps * self.stride)  # fmt: skip
        return {f"operator_gap_{name}": value for name, value in gap.items() if value is not None}


class OraclePolicy:
    """The simulator's scripted teleoperator, with privileged access to the scene and world of
    ``sim`` (a ``SimAdapter``); it runs through the same loop and gate as a network."""

    name = "oracle"

    def __init__(self, spec: RobotSpec, sim: SimAdapter) -> None:
        self.spec = spec
        self._sim = sim
        self._expert: Any = None

    def reset(self) -> None:
        from xbg.sim.expert import Expert

        self._expert = Expert(self._sim.current_scene, spec=self.spec)

    def preprocess(self, frame: RunnerFrame) -> RunnerFrame:
        return frame

    def infer(self, frame: RunnerFrame) -> np.ndarray:
        joint_ref_rad, walk_goal = self._expert.act(self._sim.env)
        return np.concatenate([np.asarray(joint_ref_rad, np.float64), np.asarray(walk_goal, np.float64)])
