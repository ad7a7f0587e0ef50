"""A network's joints with another network's walking values: the walking split.

A network trained with the walking values weighing more in its loss (``xbg train --set
walk_weight=4``) serves walking better and gestures worse (docs/journal.md, "A walking network
of its own"), so the policy sends the joints of one network and the three walking values of
the other. Both are full ``PolicyRunner``s that see the same frames and warm up on the same
ticks. Such a walking network also walks more readily, where no walk was asked too; with
``walk_start_agree`` a standing robot starts a walk only when the joint network's own walking
values ask for one as well (some value at least that far from zero); until then the joint
network's values are sent, and once walking, the walking network's.

Where the two backbones are the same (the paper's frozen one, equal weights and settings),
each frame's backbone maps are computed once and given to both networks: the outputs are
those of two separate runners, bit for bit, and a tick of the small preset costs one backbone
(5 ms at 96 px on one core) less.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from xbg.runtime.ensemble import EnsembleRunner
from xbg.runtime.runner import PolicyRunner, PreparedFrame, same_backbone, stream_key
from xbg.spec.control import RunnerFrame
from xbg.spec.errors import CheckpointError


@dataclass(frozen=True)
class SplitFrame:
    """One frame prepared by both networks (each z-scores with its own statistics); the crops
    are the same (equal image sizes), so the recorder reads the joint network's.
    ``walking``: a walking goal was sent on the previous tick."""

    joints: PreparedFrame
    walking_net: PreparedFrame
    walking: bool

    @property
    def time_s(self) -> float:
        return self.joints.time_s

    @property
    def rgb_u8(self) -> np.ndarray:
        return self.joints.rgb_u8

    @property
    def depth_mm(self) -> np.ndarray:
        return self.joints.depth_mm


class SplitRunner:
    """``PolicyRunner``'s interface over two runners: ``joints``' joint positions and
    ``walking``'s walking values (from standing, with ``walk_start_agree``, only once
    ``joints``' own walking values ask for a walk; module docstring)."""

    name = "network+walking"

    def __init__(self, joints: PolicyRunner | EnsembleRunner, walking: PolicyRunner, *, walk_start_agree: float | None = None) -> None:
        if walk_start_agree is not None and not 0.0 < walk_start_agree <= 1.0:
            raise ValueError(f"walk_start_agree must be in (0, 1], got {walk_start_agree}")
        mine, theirs = stream_key(joints), stream_key(walking)  # equal: both emit on the same ticks
        if mine != theirs:
            raise CheckpointError(f"the walking network differs from the joint network in robot, image size, window, "
                                  f"runner settings or chunk: {theirs} against {mine}")
        self.joints, self.walking = joints, walking
        self.spec = joints.spec
        self.image_size = joints.image_size
        self.window = joints.window  # the walking network's is the same (checked above)
        self.config = joints.config  # the runtime's settings, also the same
        self.walk_start_agree = walk_start_agree
        self.shares_backbone = same_backbone(joints, walking)
        self._walking = False  # the newest inferred frame's ``SplitFrame.walking``, for latest_output

    def _combine(self, joints_out: np.ndarray, walking_out: np.ndarray, *, walking: bool) -> np.ndarray:
        """(24,): the joint network's joints and the walking network's walking values (or,
        standing under ``walk_start_agree`` with no walk asked by the joint network, its own)."""
        n_walk = self.spec.n_walk
        own, walk = joints_out[-n_walk:], walking_out[-n_walk:]
        if self.walk_start_agree is not None and not walking and np.max(np.abs(own)) < self.walk_start_agree:
            walk = own
        return np.concatenate([joints_out[:-n_walk], walk])

    def reset(self) -> None:
        self.joints.reset()
        self.walking.reset()
        self._walking = False

    def preprocess(self, frame: RunnerFrame) -> SplitFrame:
        return SplitFrame(self.joints.preprocess(frame), self.walking.preprocess(frame),
                          walking=bool(np.any(frame.walk_goal != 0.0)))  # fmt: skip

    def infer(self, prepared: SplitFrame) -> np.ndarray | None:
        """(24,) the two due outputs combined (``_combine``), or None while they warm up."""
        maps = None
        if self.shares_backbone and not self.joints.is_repeat(prepared.joints):
            maps = self.joints.rgb_features(prepared.joints)
        a = self.joints.infer(prepared.joints, rgb_features=maps)
        b = self.walking.infer(prepared.walking_net, rgb_features=maps)
        if a is None and b is None:
            return None
        if a is None or b is None:  # cannot happen with equal configs; never send half a command
            raise RuntimeError("the joint and walking networks disagree on whether an output is due")
        self._walking = prepared.walking
        return self._combine(a, b, walking=prepared.walking)

    def push(self, frame: RunnerFrame) -> np.ndarray | None:
        """``infer(preprocess(frame))``."""
        return self.infer(self.preprocess(frame))

    @property
    def latest_output(self) -> np.ndarray | None:
        a, b = self.joints.latest_output, self.walking.latest_output
        return None if a is None or b is None else self._combine(a, b, walking=self._walking)

    @property
    def latest_belief(self) -> np.ndarray | None:
        """Both networks' mean behaviour belief; None unless each has one."""
        a, b = self.joints.latest_belief, self.walking.latest_belief
        return None if a is None or b is None else (a + b) / 2
