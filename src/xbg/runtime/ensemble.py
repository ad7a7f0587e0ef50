"""Several networks trained the same way, their outputs averaged: an ensemble.

Networks trained with different seeds on the same demonstrations differ closed loop by about
10 points of success (docs/journal.md), while each one's open-loop error is small: their
mistakes are partly their own. The ensemble sends the mean of the members' due outputs
(joints and walking values), so the robot follows what they agree on. Every member is a full
``PolicyRunner`` that sees the same frames with the fed-back state it would see alone, warms
up on the same ticks and keeps its own window; the mean is taken after each member's
schedule, which for the "due" schedule equals scheduling the mean of their chunks (a mean of
means over the same due steps).

Where the members' backbones are the same (the paper's frozen one: every training has the
same seed-0 weights), each frame's backbone maps are computed once and given to all of them:
the members' outputs are those of separate runners, bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import torch

from xbg.runtime.runner import PolicyRunner, PreparedFrame, same_backbone, stream_key
from xbg.spec.control import RunnerFrame
from xbg.spec.errors import CheckpointError

if TYPE_CHECKING:
    from xbg.model.xbg_net import XBGNet


@dataclass(frozen=True)
class EnsembleFrame:
    """One frame prepared by every member (each z-scores with its own statistics); the crops
    are the same (equal image sizes), so the recorder reads the first member's."""

    members: tuple[PreparedFrame, ...]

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
    """``PolicyRunner``'s interface over K >= 2 runners: the mean of their due (24,) outputs."""

    name = "ensemble"

    def __init__(self, members: list[PolicyRunner]) -> None:
        if len(members) < 2:
            raise ValueError(f"an ensemble needs at least 2 networks, got {len(members)}")
        first = stream_key(members[0])
        for i, member in enumerate(members[1:], start=1):
            if stream_key(member) != first:
                raise CheckpointError(f"ensemble member {i} differs from member 0 in robot, image size, window, "
                                      f"runner settings or chunk: {stream_key(member)} against {first}")
        self.members = members
        self.spec = members[0].spec
        self.image_size = members[0].image_size
        self.window = members[0].window
        self.config = members[0].config
        self.shares_backbone = all(same_backbone(members[0], m) for m in members[1:])

    @property
    def model(self) -> XBGNet:
        """The first member's network: its configuration and backbone stand for all of them
        (checked equal where it matters: window, chunk, image size; backbone in ``shares_backbone``)."""
        return self.members[0].model

    def reset(self) -> None:
        for member in self.members:
            member.reset()

    def preprocess(self, frame: RunnerFrame) -> EnsembleFrame:
        return EnsembleFrame(tuple(m.preprocess(frame) for m in self.members))

    def is_repeat(self, prepared: EnsembleFrame) -> bool:
        return self.members[0].is_repeat(prepared.members[0])

    def rgb_features(self, prepared: EnsembleFrame) -> torch.Tensor:
        return self.members[0].rgb_features(prepared.members[0])

    def infer(self, prepared: EnsembleFrame, *, rgb_features: torch.Tensor | None = None) -> np.ndarray | None:
        """(24,) the mean of the members' due outputs, or None while they warm up.
        ``rgb_features``: this frame's backbone maps if already computed (by a runner whose
        backbone is the first member's); used only where the members share it."""
        if rgb_features is None and self.shares_backbone and not self.is_repeat(prepared):
            rgb_features = self.rgb_features(prepared)
        # The maps are the first member's (given or computed); the others take them only if equal.
        maps = [rgb_features] + [rgb_features if self.shares_backbone else None] * (len(self.members) - 1)
        outs = [m.infer(p, rgb_features=f) for m, p, f in zip(self.members, prepared.members, maps)]
        if all(o is None for o in outs):
            return None
        if any(o is None for o in outs):  # cannot happen with equal stream keys; never send part of a mean
            raise RuntimeError("the ensemble's networks disagree on whether an output is due")
        return np.mean(outs, axis=0)

    def push(self, frame: RunnerFrame) -> np.ndarray | None:
        """``infer(preprocess(frame))``."""
        return self.infer(self.preprocess(frame))

    @property
    def latest_output(self) -> np.ndarray | None:
        outs = [m.latest_output for m in self.members]
        return None if any(o is None for o in outs) else np.mean(outs, axis=0)

    @property
    def latest_belief(self) -> np.ndarray | None:
        """The members' mean behaviour belief; None unless each has one."""
        beliefs = [m.latest_belief for m in self.members]
        return None if any(b is None for b in beliefs) else np.mean(beliefs, axis=0)
