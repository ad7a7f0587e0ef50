"""Keyframe weighting: more loss on the windows the robot's own history does not predict.

A network that sees its joints learns to continue their motion: on most windows that is
right, so the loss rewards it, and the few windows where something seen must change the
motion (an onset, a stop) weigh little. Closed loop, that network never starts a motion
(the copycat problem). Keyframe-focused imitation (Wen et al., 2021) weights each window by
how badly a history-only predictor does on it; here that predictor is the state's own
constant-velocity extrapolation over the lookahead, which needs no second network.
Measured on the demo's demonstrations: 10 % of the windows hold 80 % of that error.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

from xbg.model.config import WALK_OUTPUTS
from xbg.train.config import LOSSES


def keyframe_weights(state: torch.Tensor, target: torch.Tensor, *, n_currents: int, lookahead_steps: int,
                     strength: float) -> torch.Tensor:
    """Per-window loss weights, mean 1.

    Args:
        state: (B, T, S) z-scored inputs; features ``n_currents:`` are the targets' quantities.
        target: (B, Y) z-scored, ``lookahead_steps`` window steps after the newest input.
        strength: 0 gives equal weights; ``w = 1 + strength * e / mean(e)`` before
            normalising, with ``e`` the extrapolation's squared error of each window.

    Returns:
        (B,) float32 weights that sum to B.
    """
    last, previous = state[:, -1, n_currents:], state[:, -2, n_currents:]
    extrapolated = last + (last - previous) * lookahead_steps
    error = (target - extrapolated).float().pow(2).mean(dim=1)
    weights = 1.0 + strength * error / error.mean().clamp_min(1e-12)
    return weights / weights.mean()


def weighted_loss(pred: torch.Tensor, target: torch.Tensor, weights: torch.Tensor | None, *,
                  loss: str = "mse", walk_weight: float = 1.0) -> torch.Tensor:
    """Mean squared ("mse", the paper) or absolute ("l1") error over (B, Y), windows weighted
    by ``weights`` (B,) of mean 1 and values by ``value_weights(Y, walk_weight)``. The L1
    optimum is the conditional median rather than the mean: where the data hold "moved" and
    "not yet" for the same inputs, it picks one."""
    per_window = value_errors(pred, target, loss=loss, walk_weight=walk_weight).mean(dim=1)
    return per_window.mean() if weights is None else (weights * per_window).mean()


def horizon_weights(state: torch.Tensor, target: torch.Tensor, *, lookaheads: Sequence[int], n_currents: int,
                    strength: float) -> torch.Tensor | None:
    """(B, K) keyframe weights of a (B, K, Y) chunk target, horizon k ``lookaheads[k]`` window
    steps ahead, each from its own extrapolation (``keyframe_weights``); None at ``strength`` 0."""
    if strength <= 0:
        return None
    return torch.stack([keyframe_weights(state, target[:, k], n_currents=n_currents, lookahead_steps=int(steps),
                                         strength=strength) for k, steps in enumerate(lookaheads)], dim=1)


def chunk_loss(pred: torch.Tensor, target: torch.Tensor, weights: torch.Tensor | None, *, loss: str = "mse",
               walk_weight: float = 1.0) -> torch.Tensor:
    """``weighted_loss`` of an action chunk, averaged over its K horizons.

    Args:
        pred, target: (B, K, Y) z-scored.
        weights: (B, K) per-horizon window weights (``horizon_weights``), or None.
    """
    total = pred.new_zeros(())
    for k in range(pred.shape[1]):
        w = None if weights is None else weights[:, k]
        total = total + weighted_loss(pred[:, k], target[:, k], w, loss=loss, walk_weight=walk_weight)
    return total / pred.shape[1]


def value_errors(pred: torch.Tensor, target: torch.Tensor, *, loss: str, walk_weight: float = 1.0) -> torch.Tensor:
    """(B, Y) squared ("mse") or absolute ("l1") error of every output value, times
    ``value_weights(Y, walk_weight)`` (left out at 1, where they are all 1)."""
    if loss not in LOSSES:
        raise ValueError(f"loss must be one of {LOSSES}, got {loss!r}")
    error = pred - target
    error = error.pow(2) if loss == "mse" else error.abs()
    if walk_weight == 1.0:
        return error
    return error * value_weights(target.shape[1], walk_weight).to(error.device)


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
