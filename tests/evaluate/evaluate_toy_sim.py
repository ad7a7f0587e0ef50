"""A toy simulation that honours ``xbg.evaluate.rollout.Simulation``, for the loop's own tests.

It scores "right shoulder raised" as a response; the real predicates are the simulator's and
are exercised in ``test_evaluate_closed_loop.py``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from xbg.spec.control import Observation, RunnerFrame
from xbg.spec.robot import ICUB_SIM

SHOULDER = ICUB_SIM.joint_names.index("r_shoulder_pitch")
_LO, _HI = ICUB_SIM.limits_rad()
REST = np.clip(np.full(ICUB_SIM.n_joints, 0.1), _LO + 0.1, _HI - 0.1)
"""The toy robot's pose at reset: 0.1 rad, inside every limit (the watchdog refuses one beyond)."""


@dataclass
class ToyOutcome:
    success: bool
    reason: str
    response_time_s: float | None
    detail: str = ""
    measures: dict[str, float] = field(default_factory=dict)


@dataclass(kw_only=True)
class ToySegmentOutcome(ToyOutcome):
    start_s: float
    cue_s: float
    arms_from_rest_rad: float
    walking_fraction: float = 0.0


class ToyBackend:
    """The toy world as the loop's ``Backend``: ``read`` steps it with the last command sent
    (the first read returns the reset frame), as the simulator's backend does."""

    def __init__(self, sim: ToySim, clock: Any) -> None:
        self.sim, self.clock, self._first = sim, clock, True
        self._q, self._walk = sim.q.copy(), np.zeros(3)

    def read(self) -> Observation:
        if not self._first:
            self.sim.step(self._q, self._walk)
        self._first = False
        t = self.clock.now_s()
        return Observation(rgb=np.full((12, 16, 3), 7, np.uint8), depth_mm=np.full((12, 16), 1500, np.uint16),
                           camera_stamp_s=t, depth_stamp_s=t, joint_pos_rad=self.sim.q.copy(),
                           motor_current=np.zeros(8), joint_stamp_s=t, frame_time_s=self.sim.steps / 30)  # fmt: skip

    def send(self, joint_ref_rad: np.ndarray, walk_goal: np.ndarray) -> None:
        self._q, self._walk = np.asarray(joint_ref_rad, np.float64), np.asarray(walk_goal, np.float64)

    def close(self) -> None:
        pass


class ToySim:
    """A 3 s scene (1 s per interaction of a chain) whose cue comes at 0.5 s."""

    def __init__(self) -> None:
        self.spec = ICUB_SIM
        self.q = np.zeros(ICUB_SIM.n_joints)
        self.steps = 0
        self.raised_at: int | None = None
        self.behaviour = ""
        self.seeds: list[int] = []
        self.current_scene: dict[str, Any] | None = None

    def scene(self, behaviour: str, seed: int, appearance: str) -> dict[str, Any]:
        self.seeds.append(seed)
        return {"behaviour": behaviour, "seed": seed, "appearance": appearance}

    def duration_s(self, scene: Any) -> float:
        return float(len(scene["chain"])) if "chain" in scene else 3.0

    def cue_s(self, scene: Any) -> float:
        return 0.5

    def backend(self, scene: Any, *, clock: Any) -> ToyBackend:
        self.current_scene = scene
        self.q = REST.copy()
        self.steps, self.raised_at, self.behaviour = 0, None, scene["behaviour"]
        self._chain = scene.get("chain", [])
        return ToyBackend(self, clock)

    def step(self, joint_ref_rad: np.ndarray, walk_goal: np.ndarray) -> None:
        assert joint_ref_rad.shape == (21,) and walk_goal.shape == (3,)
        self.q = joint_ref_rad.copy()
        self.steps += 1
        if self.raised_at is None and self.q[SHOULDER] < -0.8:
            self.raised_at = self.steps

    def score(self) -> ToyOutcome:
        responded = self.raised_at is not None
        if self.behaviour in ("idle", "passerby"):
            if responded:
                return ToyOutcome(False, "false_trigger", None, f"the right shoulder rose past -0.8 rad at step {self.raised_at}")
            return ToyOutcome(True, "success", None)
        if not responded:
            return ToyOutcome(False, "no_response", None, "the right shoulder never rose past -0.8 rad")
        ok = self.behaviour == "handwave"
        return ToyOutcome(ok, "success" if ok else "wrong_behaviour", self.raised_at / 30)

    # -- blending: each behaviour of the chain lasts 1 s (30 steps) ------------------------
    def blend_scene(self, behaviours: list[str], seed: int, appearance: str) -> dict[str, Any]:
        self.seeds.append(seed)
        return {"behaviour": "blend", "chain": list(behaviours), "seed": seed}

    def score_segments(self) -> list[ToySegmentOutcome]:
        # A still arm counts as answering anything but handwave, so both outcomes occur.
        raised = self.raised_at is not None
        offset = float(np.abs(self.q - REST).max())  # the final pose stands for every cue
        return [ToySegmentOutcome(ok, "success" if ok else "wrong_behaviour", None, start_s=i, cue_s=i + 0.5,
                                  arms_from_rest_rad=offset)
                for i, ok in enumerate((b == "handwave") == raised for b in self._chain)]  # fmt: skip


# -- factories for worker processes (module level, so "spawn" children can unpickle them) --
def broken_sim() -> ToySim:
    raise RuntimeError("no simulator here: the scene file is missing")


class SelfKillingPolicy:
    """Holds still, and SIGKILLs its own process at its ``kill_at``-th tick (a worker killed mid-trial)."""

    name = "self_killing"

    def __init__(self, sim: Any = None, kill_at: int = 5) -> None:
        self.kill_at, self.ticks = kill_at, 0

    def reset(self) -> None:
        self.ticks = 0

    def preprocess(self, frame: RunnerFrame) -> RunnerFrame:
        return frame

    def infer(self, frame: RunnerFrame) -> np.ndarray:
        import os
        import signal

        self.ticks += 1
        if self.ticks >= self.kill_at:
            os.kill(os.getpid(), signal.SIGKILL)
        return np.concatenate([frame.joint_pos_rad, np.zeros(3)])
