"""The simulator as a backend: ``SimEnv`` in-process (the only runtime module importing ``xbg.sim``).

``read`` advances the world by one 30 Hz frame with the last command sent (the command of
tick k acts during [k, k+1]) and returns the new observation, stamped with the loop clock
when the render finished (the watchdog's view) and carrying the world time as
``frame_time_s`` (the runner's window geometry: the world waits for a late loop, so a slow
tick drops no frame); the very first read returns the reset frame. ``send`` only stores
the command, so physics and rendering are timed as the "read" stage, like a camera +
encoder read on the robot. The simulator's images are already RGB and uint16 millimetres.
The fed-back walking value is the loop's own sent goal (see ``runner``); the simulator's
``walk_goal`` (as applied) is recorded as an extra only when recording.
"""

from __future__ import annotations

import numpy as np

from xbg.runtime.backend import BackendWriteError
from xbg.spec.control import Observation
from xbg.runtime.clock import Clock
from xbg.sim.env import SimEnv, SimObservation
from xbg.sim.scene import Scene
from xbg.spec.timing import TIMING


class SimBackend:
    """``Backend`` over an in-process ``SimEnv``."""

    def __init__(self, env: SimEnv, scene: Scene, *, clock: Clock) -> None:
        self.env = env
        self.clock = clock
        self.spec = env.spec
        self._pending: SimObservation | None = env.reset(scene)
        self._joint_ref_rad = np.asarray(self._pending.joint_pos_rad, np.float64).copy()
        self._walk_goal = np.zeros(self.spec.n_walk)
        self.frames = 0

    @classmethod
    def create(
        cls, *, behaviour: str, seed: int, clock: Clock, appearance: str = "train", image_size: int = TIMING.image_size,
        depth_model: str = "exact",
    ) -> SimBackend:
        """A ``behaviour`` scene drawn by ``seed`` from the ``appearance`` pool, its head camera at
        ``image_size`` px with ``depth_model``'s depth (``xbg.sim.depth_model``)."""
        from xbg.sim.depth_model import depth_sensor

        scene = Scene.sample(behaviour, seed, appearance)  # type: ignore[arg-type]
        return cls(SimEnv(scene, image_size=image_size, depth=depth_sensor(depth_model)), scene, clock=clock)

    def read(self) -> Observation:
        if self._pending is not None:
            sim_obs, self._pending = self._pending, None
        else:
            sim_obs = self.env.step(self._joint_ref_rad, self._walk_goal)
        self.frames += 1
        t = self.clock.now_s()
        return Observation(
            rgb=sim_obs.rgb, depth_mm=sim_obs.depth_mm, camera_stamp_s=t, depth_stamp_s=t,
            joint_pos_rad=np.asarray(sim_obs.joint_pos_rad, np.float64),
            motor_current=np.asarray(sim_obs.motor_current, np.float64), joint_stamp_s=t,
            frame_time_s=float(sim_obs.time_s),
            extra={"sim_time_s": np.asarray(sim_obs.time_s), "sim_walk_goal": np.asarray(sim_obs.walk_goal)},
        )  # fmt: skip

    def send(self, joint_ref_rad: np.ndarray, walk_goal: np.ndarray) -> None:
        q = np.asarray(joint_ref_rad, np.float64)
        w = np.asarray(walk_goal, np.float64)
        finite = np.isfinite(q).all() and np.isfinite(w).all()
        if q.shape != (self.spec.n_joints,) or w.shape != (self.spec.n_walk,) or not finite:
            raise BackendWriteError(f"refusing command of shapes {q.shape}, {w.shape} with non-finite values")
        self._joint_ref_rad = q.copy()
        self._walk_goal = w.copy()

    def close(self) -> None:
        self.env.close()
