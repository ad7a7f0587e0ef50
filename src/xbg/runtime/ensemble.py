"""Several trained networks run as one policy: their outputs averaged before the safety gate.

Networks trained with different seeds fail on different scenes (measured in the simulator:
each of three runs on the same data failed a different behaviour), so the mean of their
outputs is steadier than any one of them. Each member is a full ``PolicyRunner`` that sees
the same frames; the mean is taken in physical units (joint radians, walking values in
[-1, 1]) because each member z-scores with the statistics of its own training split. The
gate then applies its limits, step caps and walking dead-band to the mean, as to one network.

A walking network splits the outputs instead: the joints come from the members, the three
walking values from networks of their own (``walking_members``; e.g. one trained with the
walking values weighing more in its loss, whose encoder then serves walking better and
gestures worse, measured in docs/experiments.md). Such a network also walks more readily,
where no walk was asked too; with ``walk_start_agree`` a standing robot starts a walk only
when the joint members' own walking values ask for one as well (any of them at least that
far from zero); until then their values are sent, and once walking, the walking members'.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from xbg.runtime.runner import PolicyRunner, PreparedFrame, RunnerConfig, RunnerFrame
from xbg.spec.errors import CheckpointError
from xbg.spec.robot import RobotSpec


@dataclass(frozen=True)
class EnsembleFrame:
    """One frame prepared by every member; the crops are the same (equal image sizes), so
    the recorder reads member 0's. ``walking``: a walking goal was sent on the previous tick."""

    members: tuple[PreparedFrame, ...]
    walking: bool = False

    @property
    def time_s(self) -> float:
        return self.members[0].time_s

    @property
    def rgb_u8(self) -> np.ndarray:
        return self.members[0].rgb_u8

    @property
    def depth_mm(self) -> np.ndarray:
        return self.members[0].depth_mm


class EnsembleRunner:
    """``PolicyRunner``'s interface over ``members``: ``push`` returns their mean output, or with
    ``walking_members`` the members' mean joints and the walking members' mean walking values
    (from standing, with ``walk_start_agree``, only once the members' own ask for a walk; see
    the module docstring). Every runner sees every frame; ``members`` lists them all, the
    walking members last."""

    def __init__(self, members: Sequence[PolicyRunner], *, walking_members: Sequence[PolicyRunner] = (),
                 walk_start_agree: float | None = None) -> None:
        if not members:
            raise ValueError("an ensemble needs at least one runner")
        if walk_start_agree is not None and (not walking_members or not 0.0 < walk_start_agree <= 1.0):
            raise ValueError(f"walk_start_agree needs walking members and a value in (0, 1], got {walk_start_agree} "
                             f"with {len(walking_members)} walking members")  # fmt: skip
        runners = [*members, *walking_members]
        first = runners[0]
        for i, member in enumerate(runners[1:], start=1):
            # Same window geometry and schedule: the members warm up and emit on the same ticks.
            same = ((member.spec.name, member.config, member.image_size, member.model.config.chunk_steps)
                    == (first.spec.name, first.config, first.image_size, first.model.config.chunk_steps))
            if not same:
                raise CheckpointError(
                    f"ensemble member {i} differs from member 0 in robot, image size, chunk or window/schedule "
                    f"({member.spec.name}, {member.image_size} px, {member.config} against "
                    f"{first.spec.name}, {first.image_size} px, {first.config})"
                )
        self.members = runners
        self.spec = first.spec
        self.config = first.config
        self.image_size = first.image_size
        n = len(members)
        self._joint_rows = slice(0, n)
        self._walk_rows = slice(n, len(runners)) if walking_members else slice(0, n)
        self.walk_start_agree = walk_start_agree
        self._walking = False  # the newest inferred frame's ``EnsembleFrame.walking``, for latest_output

    @classmethod
    def from_checkpoints(
        cls, paths: Sequence[Path], *, walking_paths: Sequence[Path] = (), spec: RobotSpec | None = None,
        config: RunnerConfig | None = None, walk_start_agree: float | None = None,
    ) -> EnsembleRunner:
        def load(p: Path) -> PolicyRunner:
            return PolicyRunner.from_checkpoint(Path(p), spec=spec, config=config)

        return cls([load(p) for p in paths], walking_members=[load(p) for p in walking_paths],
                   walk_start_agree=walk_start_agree)  # fmt: skip

    def _combine(self, outs: Sequence[np.ndarray], *, walking: bool) -> np.ndarray:
        """(24,): the joints' rows averaged over the members, the walking values over theirs
        (or, standing under ``walk_start_agree`` with no walk asked by the members, theirs)."""
        stacked = np.stack(outs)
        n_walk = self.spec.n_walk
        walk = stacked[self._walk_rows, -n_walk:].mean(axis=0)
        if self.walk_start_agree is not None and not walking:
            own = stacked[self._joint_rows, -n_walk:].mean(axis=0)
            if np.max(np.abs(own)) < self.walk_start_agree:
                walk = own
        return np.concatenate([stacked[self._joint_rows, :-n_walk].mean(axis=0), walk])

    def reset(self) -> None:
        for member in self.members:
            member.reset()
        self._walking = False

    def preprocess(self, frame: RunnerFrame) -> EnsembleFrame:
        """Each member's preprocessing (they z-score the state with their own statistics)."""
        return EnsembleFrame(members=tuple(member.preprocess(frame) for member in self.members),
                             walking=bool(np.any(frame.walk_goal != 0.0)))  # fmt: skip

    def infer(self, prepared: EnsembleFrame) -> np.ndarray | None:
        """(24,) the members' due outputs combined (``_combine``), or None while they warm up."""
        outs = [member.infer(p) for member, p in zip(self.members, prepared.members, strict=True)]
        if all(o is None for o in outs):
            return None
        if any(o is None for o in outs):  # cannot happen with equal configs; never average a subset
            raise RuntimeError("ensemble members disagree on whether an output is due")
        self._walking = prepared.walking
        return self._combine(outs, walking=prepared.walking)  # type: ignore[arg-type]

    def push(self, frame: RunnerFrame) -> np.ndarray | None:
        """``infer(preprocess(frame))``."""
        return self.infer(self.preprocess(frame))

    @property
    def latest_output(self) -> np.ndarray | None:
        outs = [member.latest_output for member in self.members]
        return None if any(o is None for o in outs) else self._combine(outs, walking=self._walking)  # type: ignore[arg-type]

    @property
    def latest_belief(self) -> np.ndarray | None:
        """Every runner's mean behaviour belief (walking members too); None unless each has one."""
        beliefs = [member.latest_belief for member in self.members]
        return None if any(b is None for b in beliefs) else np.mean(np.stack(beliefs), axis=0)  # type: ignore[arg-type]


def load_runner(
    paths: Sequence[Path], *, walking_paths: Sequence[Path] = (), spec: RobotSpec | None = None,
    config: RunnerConfig | None = None, walk_start_agree: float | None = None,
) -> PolicyRunner | EnsembleRunner:
    """The runner of one checkpoint, or the ensemble of several; with ``walking_paths``, the
    walking values come from those checkpoints (``EnsembleRunner``'s walking members,
    ``walk_start_agree`` as there)."""
    if len(paths) == 1 and not walking_paths and walk_start_agree is None:  # else EnsembleRunner checks them
        return PolicyRunner.from_checkpoint(Path(paths[0]), spec=spec, config=config)
    return EnsembleRunner.from_checkpoints(paths, walking_paths=walking_paths, spec=spec, config=config,
                                           walk_start_agree=walk_start_agree)  # fmt: skip
