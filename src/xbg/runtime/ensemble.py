"""Several trained networks run as one policy: their outputs averaged before the safety gate.

Networks trained with different seeds fail on different scenes (measured in the simulator:
each of three runs on the same data failed a different behaviour), so the mean of their
outputs is steadier than any one of them. Each member is a full ``PolicyRunner`` that sees
the same frames; the mean is taken in physical units (joint radians, walking values in
[-1, 1]) because each member z-scores with the statistics of its own training split. The
gate then applies its limits, step caps and walking dead-band to the mean, as to one network.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from xbg.runtime.runner import PolicyRunner, RunnerConfig, RunnerFrame
from xbg.spec.errors import CheckpointError
from xbg.spec.robot import RobotSpec


class EnsembleRunner:
    """``PolicyRunner``'s interface over ``members``; ``push`` returns their mean output."""

    def __init__(self, members: Sequence[PolicyRunner]) -> None:
        if not members:
            raise ValueError("an ensemble needs at least one runner")
        first = members[0]
        for i, member in enumerate(members[1:], start=1):
            # Same window geometry and schedule: the members warm up and emit on the same ticks.
            if member.spec.name != first.spec.name or member.config != first.config or member.image_size != first.image_size:
                raise CheckpointError(
                    f"ensemble member {i} differs from member 0 in robot, image size or window/schedule "
                    f"({member.spec.name}, {member.image_size} px, {member.config} against "
                    f"{first.spec.name}, {first.image_size} px, {first.config})"
                )
        self.members = list(members)
        self.spec = first.spec
        self.config = first.config
        self.image_size = first.image_size

    @classmethod
    def from_checkpoints(
        cls, paths: Sequence[Path], *, spec: RobotSpec | None = None, config: RunnerConfig | None = None
    ) -> EnsembleRunner:
        return cls([PolicyRunner.from_checkpoint(Path(p), spec=spec, config=config) for p in paths])

    def reset(self) -> None:
        for member in self.members:
            member.reset()

    def push(self, frame: RunnerFrame) -> np.ndarray | None:
        """(24,) mean of the members' due outputs, or None while they warm up."""
        outs = [member.push(frame) for member in self.members]
        if all(o is None for o in outs):
            return None
        if any(o is None for o in outs):  # cannot happen with equal configs; never average a subset
            raise RuntimeError("ensemble members disagree on whether an output is due")
        return np.mean(np.stack(outs), axis=0)  # type: ignore[arg-type]

    @property
    def latest_output(self) -> np.ndarray | None:
        outs = [member.latest_output for member in self.members]
        return None if any(o is None for o in outs) else np.mean(np.stack(outs), axis=0)  # type: ignore[arg-type]
