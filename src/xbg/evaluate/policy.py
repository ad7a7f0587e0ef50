"""Policies the evaluator can run in closed loop, behind one small interface.

A policy sees the same 30 Hz observation the robot's runtime sees and answers 21 joint
references [rad] and the 3 walking values in [-1, 1]. Baselines that need no training live
here (frozen, always-wave); the trained checkpoint (``checkpoint_policy``) and the scripted
oracle (``sim_adapter``) live beside the packages they wrap.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from xbg.spec.behaviours import WAVE
from xbg.spec.robot import RobotSpec

Command = tuple[np.ndarray, np.ndarray]
"""``(joint_ref_rad (21,), walk_goal (3,))``."""


class Policy(Protocol):
    """A closed-loop controller. ``reset`` starts a trial; ``act`` answers one 30 Hz tick.

    ``reset`` gets the scene and the environment: only a privileged policy (the scripted
    oracle) may use them; a learned policy must ignore both.
    """

    name: str

    def reset(self, *, scene: Any, env: Any) -> None: ...

    def act(self, obs: Any) -> Command: ...


class FrozenPolicy:
    """Holds the pose measured at the first tick and never walks: must score 0 % (no response)."""

    name = "frozen"

    def __init__(self, spec: RobotSpec) -> None:
        self._spec = spec
        self._hold: np.ndarray | None = None

    def reset(self, *, scene: Any, env: Any) -> None:
        self._hold = None

    def act(self, obs: Any) -> Command:
        if self._hold is None:
            self._hold = np.asarray(obs.joint_pos_rad, np.float64).copy()
        return self._hold.copy(), np.zeros(self._spec.n_walk)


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
    dt_s: float = 1.0 / 30.0


class AlwaysWavePolicy:
    """Answers the human's first cue with a wave, whatever the cue asked, and keeps waving.

    It is told *when* the cue comes (the scene's first ``cue_s`` plus ``reaction_s``; from
    the start if the scene has no segments) but never *what* it asks: so it succeeds on
    handwave, gives the wrong behaviour elsewhere and triggers falsely on idle scenes. Waving
    from the very first tick instead would fail even handwave, whose predicate counts a wave
    before the human's as a false trigger.
    """

    name = "always_wave"

    def __init__(self, spec: RobotSpec, config: WaveConfig = WaveConfig(), *, reaction_s: float = 0.5) -> None:
        self._spec = spec
        self._config = config
        self._reaction_s = reaction_s
        self._start: np.ndarray | None = None
        self._start_s = 0.0
        self._tick = 0
        self._lo, self._hi = spec.limits_rad()

    def reset(self, *, scene: Any, env: Any) -> None:
        cues = [float(seg.cue_s) for seg in getattr(scene, "segments", ())]
        self._start_s = min(cues) + self._reaction_s if cues else 0.0
        self._start, self._tick = None, 0

    def act(self, obs: Any) -> Command:
        c = self._config
        if self._start is None:
            self._start = np.asarray(obs.joint_pos_rad, np.float64).copy()
        t_s = self._tick * c.dt_s - self._start_s  # time since the wave began
        self._tick += 1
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
        return np.clip(ref, self._lo, self._hi), np.zeros(self._spec.n_walk)
