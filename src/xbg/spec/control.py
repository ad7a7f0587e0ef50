"""The control loop's vocabulary, shared by the runtime, the evaluator and every policy.

One tick of ``xbg.runtime.loop.run_loop``: a ``Backend`` (runtime) returns an ``Observation``;
the loop hands the policy a ``RunnerFrame``; the policy proposes a (24,) vector
``[joint_pos_rad 21, walk 3]`` or None; the safety gate turns that into the ``Command`` sent.
Evaluation in the simulator and the robot run exactly this loop, so these types live below
both. numpy only, like the rest of ``xbg.spec``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np


@dataclass(frozen=True, kw_only=True)
class Observation:
    """One read of the robot (or of the simulated robot).

    Attributes:
        rgb: uint8 (H, W, 3), R, G, B order, any camera size.
        depth_mm: uint16 (H, W) millimetres aligned to ``rgb``, 0 = no data.
        camera_stamp_s: capture time of ``rgb`` on the loop clock [s].
        depth_stamp_s: capture time of ``depth_mm`` on the loop clock [s].
        joint_pos_rad: (n_joints,) measured positions in ``spec.joint_names`` order [rad].
        motor_current: (n_currents,) arm currents, already low-passed like training.
        joint_stamp_s: time of the joint-state sample on the loop clock [s].
        camera_ok / joint_ok: the middleware's own return code for the last read; a False
            read may still carry old data (YARP fills buffers with the previous sample).
    """

    rgb: np.ndarray
    depth_mm: np.ndarray
    camera_stamp_s: float
    depth_stamp_s: float
    joint_pos_rad: np.ndarray
    motor_current: np.ndarray
    joint_stamp_s: float
    camera_ok: bool = True
    joint_ok: bool = True
    frame_time_s: float | None = None
    """The camera's own frame time, used for the window geometry (``None``: ``camera_stamp_s``).
    The simulator sets its world time."""
    extra: dict[str, np.ndarray] = field(default_factory=dict)
    """Backend-specific arrays to record (e.g. simulator state)."""


@dataclass(frozen=True, kw_only=True)
class RunnerFrame:
    """The inputs of one tick as a policy sees them, in the backend's native image size.

    Attributes:
        time_s: camera frame time [s].
        rgb: uint8 (H, W, 3) RGB. depth_mm: uint16 (H, W) millimetres.
        motor_current: (8,) low-passed currents. joint_pos_rad: (21,) measured [rad].
        walk_goal: (3,) walking goal sent on the previous tick, in [-1, 1].
    """

    time_s: float
    rgb: np.ndarray
    depth_mm: np.ndarray
    motor_current: np.ndarray
    joint_pos_rad: np.ndarray
    walk_goal: np.ndarray


@dataclass(frozen=True, kw_only=True)
class Command:
    """What the gate lets out: (n_joints,) references [rad], (3,) walking goal, and why."""

    joint_ref_rad: np.ndarray
    walk_goal: np.ndarray
    mode: str
    reasons: tuple[str, ...] = ()


class Policy(Protocol):
    """What the loop runs each tick: ``infer(preprocess(frame))`` -> (24,) proposal or None.

    None means "nothing to propose yet" (warm-up); the gate then HOLDs. ``reset`` forgets
    everything seen (a new trial or session). ``name`` labels reports. The trained network
    (``xbg.runtime.runner.PolicyRunner``) and the reference policies of ``xbg.evaluate``
    (scripted operator, frozen, always-wave) implement it; a policy that can say what its
    newest frame showed also has ``latest_belief`` ((C,) probabilities or None).
    """

    name: str

    def reset(self) -> None: ...

    def preprocess(self, frame: RunnerFrame) -> Any: ...

    def infer(self, prepared: Any) -> np.ndarray | None: ...
