"""Reference policies that need no training: what a learned policy is measured against.

Each implements the loop's one ``Policy`` protocol (``xbg.spec.control``) and runs through the
same loop and safety gate as a trained network. A policy that is told something about the
scene (the always-wave policy: when the cue comes; the scripted operator in ``sim_adapter``:
everything) reads it from the ``Simulation`` it is built with, at ``reset``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from xbg.spec.behaviours import WAVE
from xbg.spec.control import RunnerFrame
from xbg.spec.robot import RobotSpec

BASELINES: tuple[str, ...] = ("oracle", "frozen", "always_wave")
"""The reference policies ``xbg eval --baseline`` runs (the oracle lives in ``sim_adapter``)."""


class FrozenPolicy:
    """Holds the pose measured at the first tick and never walks: must score 0 % (no response)."""

    name = "frozen"

    def __init__(self, spec: RobotSpec) -> None:
        self._spec = spec
        self._hold: np.ndarray | None = None

    def reset(self) -> None:
        self._hold = None

    def preprocess(self, frame: RunnerFrame) -> RunnerFrame:
        return frame

    def infer(self, frame: RunnerFrame) -> np.ndarray:
        if self._hold is None:
            self._hold = np.asarray(frame.joint_pos_rad, np.float64).copy()
        return np.concatenate([self._hold, np.zeros(self._spec.n_walk)])


@dataclass(frozen=True, kw_only=True)
class WaveConfig:
    """Right-arm wave: the arm raised beside the head, swinging about the shoulder yaw.

    Angles in rad for the XBG joint names; ``swing`` joints oscillate by ``amplitude_rad``
    around their raised value at ``frequency_hz``; the arm is raised over ``raise_s``. The
    defaults are the scripted operator's wave (``xbg.spec.behaviours.WAVE``) on the right arm.
    """

    raised_rad: tuple[tuple[str, float], ...] = tuple(
        (f"r_{joint}", float(np.deg2rad(deg))) for joint, deg in WAVE.pose_deg
    )
    swing: tuple[str, ...] = ("r_shoulder_yaw",)
    amplitude_rad: float = float(np.deg2rad(WAVE.yaw_amplitude_deg))
    frequency_hz: float = WAVE.frequency_hz
    raise_s: float = 0.9


class AlwaysWavePolicy:
    """Answers the human's first cue with a wave, whatever the cue asked, and keeps waving.

    It is told *when* the cue comes (``sim.cue_s`` of the scene being run, plus ``reaction_s``;
    from the start without a ``sim``) but never *what* it asks: so it succeeds on handwave,
    gives the wrong behaviour elsewhere and triggers falsely on idle scenes. Waving from the
    very first tick instead would fail even handwave, whose predicate counts a wave before the
    human's as a false trigger.
    """

    name = "always_wave"

    def __init__(self, spec: RobotSpec, sim: Any = None, config: WaveConfig = WaveConfig(), *,
                 reaction_s: float = 0.5) -> None:
        self._spec = spec
        self._sim = sim
        self._config = config
        self._reaction_s = reaction_s
        self._start: np.ndarray | None = None
        self._start_s = 0.0
        self._lo, self._hi = spec.limits_rad()

    def reset(self) -> None:
        scene = None if self._sim is None else self._sim.current_scene
        self._start_s = 0.0 if scene is None else self._sim.cue_s(scene) + self._reaction_s
        self._start = None

    def preprocess(self, frame: RunnerFrame) -> RunnerFrame:
        return frame

    def infer(self, frame: RunnerFrame) -> np.ndarray:
        c = self._config
        if self._start is None:
            self._start = np.asarray(frame.joint_pos_rad, np.float64).copy()
        t_s = float(frame.time_s) - self._start_s  # time since the wave began
        ref = self._start.copy()
        if t_s > 0:
            # Blend from the start pose so the wave never jumps.
            blend = min(1.0, t_s / c.raise_s)
            for name, value in c.raised_rad:
                i = self._spec.joint_names.index(name)
                ref[i] = (1 - blend) * self._start[i] + blend * value
            for name in c.swing:
                i = self._spec.joint_names.index(name)
                ref[i] += blend * c.amplitude_rad * np.sin(2 * np.pi * c.frequency_hz * t_s)
        return np.concatenate([np.clip(ref, self._lo, self._hi), np.zeros(self._spec.n_walk)])
