"""The loss of a network that decides whether to walk (``ModelConfig.walk_decision``).

The operator either keeps the robot standing (walking goal 0) or walks it at 0.5-1.0 of full
scale. A plain regression of the walking goal averages the two wherever the network is unsure
when a walk starts, and values under the runtime's 20 % dead-band never move the robot
(traced: a network proposing 0.15-0.28 forward for 10 s while its operator walked at
0.6-1.0; the robot never set off). Here the head's extra logit learns whether the operator
moves the robot at the target time (binary cross-entropy), and the walking values are
regressed on the windows where it does only, so they learn how fast, not how likely.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F

from xbg.dataset.stats import NormStats
from xbg.model.config import WALK_OUTPUTS
from xbg.spec.robot import RobotSpec
from xbg.train.keyframes import value_errors

MOVING = 0.05  # |walking value| (fraction of full scale) that moves the robot: the joypad's dead-zone


@dataclass(frozen=True)
class WalkScale:
    """Z-scoring of the walking values: ``rest_z`` (W,), the z-scores of standing still
    (walking values 0), and ``std`` (W,), full-scale fractions per z unit."""

    rest_z: torch.Tensor
    std: torch.Tensor

    @classmethod
    def from_stats(cls, stats: NormStats, spec: RobotSpec) -> WalkScale:
        end = stats.target_slice(spec).stop  # the targets, and so the state, end with the walking values
        mean, std = stats.mean[end - WALK_OUTPUTS : end], stats.std[end - WALK_OUTPUTS : end]
        return cls(rest_z=torch.tensor(-mean / std, dtype=torch.float32), std=torch.tensor(std, dtype=torch.float32))

    def moving(self, target: torch.Tensor) -> torch.Tensor:
        """(B, Y) z-scored targets -> (B,) bool: some walking value is at least ``MOVING``."""
        walk = target[:, -WALK_OUTPUTS:]
        physical = (walk - self.rest_z.to(walk.device)) * self.std.to(walk.device)
        return (physical.abs() >= MOVING).any(dim=1)


def decision_loss(raw: torch.Tensor, target: torch.Tensor, weights: torch.Tensor | None, *, walk: WalkScale,
                  loss: str = "mse", walk_weight: float = 1.0) -> torch.Tensor:
    """Mean over windows (weighted by ``weights`` (B,) of mean 1) and over the Y + 1 head values.

    Args:
        raw: (B, Y + 1) head values before the decision: the outputs, then the walking logit.
        target: (B, Y) z-scored.
        loss: "mse" or "l1" on the outputs; the walking values' errors count on moving
            windows only, and the logit's value is its binary cross-entropy against moving.
        walk_weight: the outputs' errors weighted as in ``value_errors``.
    """
    y = target.shape[1]
    moving = walk.moving(target)
    per_value = value_errors(raw[:, :y], target, loss=loss, walk_weight=walk_weight)
    keep = torch.ones_like(per_value)
    keep[:, y - WALK_OUTPUTS :] = moving[:, None].to(keep.dtype)
    bce = F.binary_cross_entropy_with_logits(raw[:, y], moving.to(raw.dtype), reduction="none")
    per_window = ((per_value * keep).sum(dim=1) + bce) / (y + 1)
    return per_window.mean() if weights is None else (weights * per_window).mean()
