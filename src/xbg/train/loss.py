"""The training loss, built once per run (``TrainingLoss.from_config``): the mean squared error
of every chunk horizon on z-scored targets, windows weighted by the keyframe weighting
(``xbg.train.keyframes``) and the walking values by ``walk_weight``, plus the behaviour
head's cross-entropy (``behaviour_weight``). At the paper's settings (keyframe weight 0, walk
weight 1, behaviour weight 0, one horizon) it is the plain MSE over the 24 outputs.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F

from xbg.model.config import WALK_OUTPUTS
from xbg.train.batch import BatchPrediction
from xbg.train.config import TrainConfig
from xbg.train.keyframes import horizon_weights


def value_weights(n_values: int, walk_weight: float) -> torch.Tensor:
    """(Y,) float32 weights of mean 1: ``walk_weight`` times as much on each of the last
    ``WALK_OUTPUTS`` values (the walking goal) as on each joint (all 1 at ``walk_weight`` 1)."""
    w = torch.ones(n_values)
    if walk_weight == 1.0:
        return w
    if walk_weight <= 0 or n_values <= WALK_OUTPUTS:
        raise ValueError(f"walk_weight must be > 0 and the outputs more than the {WALK_OUTPUTS} walking values, "
                         f"got {walk_weight} for {n_values}")
    w[n_values - WALK_OUTPUTS :] = walk_weight
    return w / w.mean()


def weighted_loss(pred: torch.Tensor, target: torch.Tensor, weights: torch.Tensor | None, *,
                  walk_weight: float = 1.0) -> torch.Tensor:
    """Mean squared error over (B, Y), windows weighted by ``weights`` (B,) of mean 1 and values
    by ``value_weights(Y, walk_weight)``."""
    error = (pred - target).pow(2)
    if walk_weight != 1.0:  # at 1 every value weighs 1: left out, so the plain MSE is exact
        error = error * value_weights(target.shape[1], walk_weight).to(error.device)
    per_window = error.mean(dim=1)
    return per_window.mean() if weights is None else (weights * per_window).mean()


def chunk_loss(pred: torch.Tensor, target: torch.Tensor, weights: torch.Tensor | None, *,
               walk_weight: float = 1.0) -> torch.Tensor:
    """``weighted_loss`` averaged over the K horizons of a chunk.

    Args:
        pred, target: (B, K, Y) z-scored.
        weights: (B, K) per-horizon window weights (``horizon_weights``), or None.
    """
    total = pred.new_zeros(())
    for k in range(pred.shape[1]):
        w = None if weights is None else weights[:, k]
        total = total + weighted_loss(pred[:, k], target[:, k], w, walk_weight=walk_weight)
    return total / pred.shape[1]


def behaviour_loss(logits: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
    """Cross-entropy of (N, C) behaviour logits against (N,) ids, frames of unknown id (-1) left
    out; 0 (still a graph node of the logits) when every id is unknown."""
    known = labels >= 0
    if not bool(known.any()):
        return logits.sum() * 0.0
    return F.cross_entropy(logits.float()[known], labels[known])


@dataclass(frozen=True, kw_only=True)
class TrainingLoss:
    """The loss of a run.

    Args:
        lookaheads: window steps ahead of each chunk horizon (``WindowDataset.chunk_lookaheads``).
        n_currents: state features before the targets' quantities (``RobotSpec.n_currents``).
        keyframe_weight, walk_weight, behaviour_weight: ``TrainConfig``'s.
    """

    lookaheads: tuple[int, ...]
    n_currents: int
    keyframe_weight: float
    walk_weight: float
    behaviour_weight: float

    @classmethod
    def from_config(cls, config: TrainConfig, *, lookaheads: tuple[int, ...], n_currents: int) -> TrainingLoss:
        return cls(lookaheads=lookaheads, n_currents=n_currents, keyframe_weight=config.keyframe_weight,
                   walk_weight=config.walk_weight, behaviour_weight=config.behaviour_weight)

    def __call__(self, out: BatchPrediction, states: torch.Tensor) -> torch.Tensor:
        """Scalar loss of one batch; ``states`` (B, T, S) are the windows' z-scored inputs
        before any noise (what the keyframe weighting extrapolates)."""
        weights = horizon_weights(states.to(out.target.device), out.target, lookaheads=self.lookaheads,
                                  n_currents=self.n_currents, strength=self.keyframe_weight)
        loss = chunk_loss(out.pred, out.target, weights, walk_weight=self.walk_weight)
        if self.behaviour_weight > 0:
            assert out.logits is not None  # TrainConfig asks for model.behaviour_classes with behaviour_weight
            loss = loss + self.behaviour_weight * behaviour_loss(out.logits, out.labels)
        return loss
