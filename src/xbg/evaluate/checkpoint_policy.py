"""A trained checkpoint as an evaluation policy: the runtime's ``PolicyRunner`` + ``SafetyGate``.

Evaluation runs the same runner and gate the robot runs: per-frame feature cache, warm-up
HOLD until 16 steps exist, limits, step caps, walking dead-band and slew. The simulator's
time is the loop clock, so the watchdog's freshness checks see 30 Hz stamps; wall-clock
inference deadlines are not simulated (inference is reported as instantaneous), because a
2-core CPU evaluating faster or slower than real time must not change a trial's outcome.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from xbg.evaluate.policy import Command
from xbg.runtime.gate_config import GateConfig
from xbg.spec.robot import RobotSpec
from xbg.spec.timing import DEFAULT_CHUNK_MIX, DEFAULT_SCHEDULE


class CheckpointPolicy:
    """Closed-loop policy from a checkpoint directory, or from several as one ensemble
    (``EnsembleRunner``: outputs averaged before the gate); ``name`` is the directory name.
    With ``walking_checkpoint`` that network's walking values are sent, the joints are the
    checkpoint's (from standing, with ``walk_start_agree``, only once the checkpoint's own ask
    for a walk: ``xbg.runtime.ensemble``)."""

    def __init__(self, checkpoint: Path | Sequence[Path], spec: RobotSpec, *, device: str = "cpu",
                 name: str | None = None, schedule: str = DEFAULT_SCHEDULE, chunk_mix: str = DEFAULT_CHUNK_MIX,
                 gate: GateConfig | None = None, walking_checkpoint: Path | None = None,
                 walk_start_agree: float | None = None) -> None:
        from xbg.runtime.ensemble import load_runner
        from xbg.runtime.runner import RunnerConfig

        paths = [Path(checkpoint)] if isinstance(checkpoint, (str, Path)) else [Path(p) for p in checkpoint]
        self.checkpoint = paths[0]
        walking = () if walking_checkpoint is None else (Path(walking_checkpoint),)
        self.name = name or (paths[0].name if len(paths) == 1 else ensemble_name(paths))
        if walking and name is None:
            self.name += f"+walking({walking[0].parent.name}/{walking[0].name})"
            if walk_start_agree is not None:
                self.name += f"@agree{walk_start_agree:g}"
        self.spec = spec
        self.gate_config = gate or GateConfig()
        self.runner: Any = load_runner(paths, walking_paths=walking, spec=spec,
                                       config=RunnerConfig(device=device, schedule=schedule, chunk_mix=chunk_mix),
                                       walk_start_agree=walk_start_agree)
        self.gate: Any = None
        self.interventions: dict[str, int] = {}
        self.proposal: np.ndarray | None = None
        """The runner's output handed to the gate on the last tick (None: HOLD), for traces."""
        self._sent_walk = np.zeros(spec.n_walk)
        self._first_tick = True

    def reset(self, *, scene: Any, env: Any) -> None:
        from xbg.runtime.gate import SafetyGate

        self.runner.reset()
        self.proposal = None
        self.gate = SafetyGate(self.spec, self.gate_config)
        self._sent_walk = np.zeros(self.spec.n_walk)
        self._first_tick = True

    def act(self, obs: Any) -> Command:
        """One tick: watchdog -> runner -> gate, as the robot loop does."""
        from xbg.runtime.backend import Observation
        from xbg.runtime.runner import RunnerFrame

        q = np.asarray(obs.joint_pos_rad, np.float64)
        if self._first_tick:
            # Armed once per trial, from the measured pose. A later disarm (faults for too
            # long) is not undone: on the robot only the operator re-arms.
            self.gate.arm(q)
            self._first_tick = False
        t = float(obs.time_s)
        robot_obs = Observation(
            rgb=obs.rgb, depth_mm=obs.depth_mm, camera_stamp_s=t, depth_stamp_s=t,
            joint_pos_rad=q, motor_current=np.asarray(obs.motor_current), joint_stamp_s=t,
        )  # fmt: skip
        faults = self.gate.check_inputs(robot_obs, t)
        proposal = None
        if not faults:
            frame = RunnerFrame(
                time_s=t, rgb=obs.rgb, depth_mm=obs.depth_mm, motor_current=obs.motor_current,
                joint_pos_rad=q, walk_goal=self._sent_walk,
            )  # fmt: skip
            proposal = self.runner.push(frame)
        self.proposal = proposal
        command = self.gate.step(now_s=t, proposal=proposal, faults=faults, inference_s=0.0)
        self.interventions = dict(self.gate.counters)
        if command is None:  # nothing to hold (start ramp switched off): stay where measured
            return q.copy(), np.zeros(self.spec.n_walk)
        self._sent_walk = np.asarray(command.walk_goal, np.float64)
        return command.joint_ref_rad, command.walk_goal

    def behaviour_belief(self) -> np.ndarray | None:
        """The runner's behaviour belief of the newest frame (``xbg.evaluate.belief``)."""
        return self.runner.latest_belief


def load_checkpoint_policy(checkpoints: str | Sequence[str], spec: RobotSpec, threads: int = 1) -> CheckpointPolicy:
    """A ``CheckpointPolicy`` (several checkpoints: their ensemble) with torch limited to
    ``threads``: through ``functools.partial``, a picklable factory for simulator worker
    processes (``GenerateConfig.takeover_policy``)."""
    import torch

    torch.set_num_threads(threads)
    paths = [Path(checkpoints)] if isinstance(checkpoints, str) else [Path(c) for c in checkpoints]
    return CheckpointPolicy(paths[0] if len(paths) == 1 else paths, spec)


def ensemble_name(paths: Sequence[Path]) -> str:
    """``ensemble(run/epoch_4+run_1/epoch_4)``: each member relative to the members' common
    parent directory (at least parent/name)."""
    absolute = [Path(p).absolute() for p in paths]
    common = Path(os.path.commonpath(absolute))
    common = min(common, *(p.parent.parent for p in absolute), key=lambda p: len(p.parts))
    return "ensemble(" + "+".join(str(p.relative_to(common)) for p in absolute) + ")"
