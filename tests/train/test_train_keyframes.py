"""Keyframe weights favour the windows a constant-velocity extrapolation of the state misses."""

from __future__ import annotations

import pytest
import torch

from xbg.train.config import TrainConfig
from xbg.train.keyframes import keyframe_weights
from xbg.train.loss import chunk_loss, value_weights, weighted_loss


def _windows() -> tuple[torch.Tensor, torch.Tensor]:
    """Three windows of one joint (no currents): at rest, moving steadily, starting to move."""
    t = torch.arange(16, dtype=torch.float32)
    rest = torch.zeros(16)
    steady = 0.1 * t  # its target, 10 steps on, is exactly the extrapolation
    state = torch.stack([rest, steady, rest])[:, :, None]
    target = torch.tensor([[0.0], [0.1 * 25], [1.0]])  # the third starts although its past was still
    return state, target


def test_weights_favour_the_window_its_history_does_not_predict() -> None:
    state, target = _windows()
    w = keyframe_weights(state, target, n_currents=0, lookahead_steps=10, strength=1.0)
    assert torch.allclose(w.sum(), torch.tensor(3.0))
    assert torch.isclose(w[0], w[1]) and w[2] > 2 * w[0]


def test_zero_strength_is_the_plain_mse() -> None:
    state, target = _windows()
    w = keyframe_weights(state, target, n_currents=0, lookahead_steps=10, strength=0.0)
    assert torch.equal(w, torch.ones(3))
    pred = torch.randn(3, 1)
    assert torch.allclose(weighted_loss(pred, target, w), torch.nn.functional.mse_loss(pred, target))
    assert torch.allclose(weighted_loss(pred, target, None), torch.nn.functional.mse_loss(pred, target))


def test_current_features_do_not_count() -> None:
    state, target = _windows()
    noisy = torch.cat([torch.randn(3, 16, 2) * 100, state], dim=2)
    assert torch.allclose(keyframe_weights(noisy, target, n_currents=2, lookahead_steps=10, strength=1.0),
                          keyframe_weights(state, target, n_currents=0, lookahead_steps=10, strength=1.0))


def test_walk_weight_weighs_the_three_walking_values_against_each_joint() -> None:
    w = value_weights(24, 4.0)
    assert torch.allclose(w.mean(), torch.tensor(1.0))  # the loss keeps its scale
    assert torch.allclose(w[21:] / w[0], torch.full((3,), 4.0)) and torch.equal(w[:21], torch.full((21,), w[0]))
    assert torch.equal(value_weights(24, 1.0), torch.ones(24))
    pred, target = torch.randn(5, 24), torch.randn(5, 24)
    sq = (pred - target).pow(2)
    expected = (sq[:, :21].sum(dim=1) + 4.0 * sq[:, 21:].sum(dim=1)).mean() / (21 + 3 * 4.0)
    assert torch.allclose(weighted_loss(pred, target, None, walk_weight=4.0), expected)
    # A chunk passes it to each horizon: an error on a walking value only counts 4x.
    chunk_target = torch.zeros(2, 3, 24)
    walk_err, joint_err = chunk_target.clone(), chunk_target.clone()
    walk_err[:, :, 22], joint_err[:, :, 5] = 1.0, 1.0
    loss = [chunk_loss(e, chunk_target, None, walk_weight=4.0)
            for e in (walk_err, joint_err)]
    assert torch.allclose(loss[0] / loss[1], torch.tensor(4.0))
    with pytest.raises(ValueError, match="walk_weight must be > 0"):
        value_weights(24, 0.0)
    with pytest.raises(ValueError, match="walk_weight must be > 0"):
        TrainConfig(walk_weight=-1.0)
