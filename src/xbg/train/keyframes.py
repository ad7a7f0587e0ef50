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


def horizon_weights(state: torch.Tensor, target: torch.Tensor, *, lookaheads: Sequence[int], n_currents: int,
                    strength: float) -> torch.Tensor | None:
    """(B, K) keyframe weights of a (B, K, Y) chunk target, horizon k ``lookaheads[k]`` window
    steps ahead, each from its own extrapolation (``keyframe_weights``); None at ``strength`` 0."""
    if strength <= 0:
        return None
    return torch.stack([keyframe_weights(state, target[:, k], n_currents=n_currents, lookahead_steps=int(steps),
                                         strength=strength) for k, steps in enumerate(lookaheads)], dim=1)
