"""The walking decision's loss and its training: standing windows do not teach walking values."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from tests.train.train_tiny_data import make_dataset, tiny_config
from xbg.model.checkpoint import load_checkpoint
from xbg.spec.robot import ERGOCUB
from xbg.train.keyframes import weighted_loss
from xbg.train.loop import train
from xbg.train.walk_decision import MOVING, WalkScale, decision_loss

SCALE = WalkScale(rest_z=torch.tensor([-2.0, 0.0, 0.0]), std=torch.tensor([0.4, 0.5, 0.05]))


def _targets(walk_physical: list[list[float]]) -> torch.Tensor:
    """(B, 24) z-scored targets: arms 0, the given walking values (fractions of full scale)."""
    walk = torch.tensor(walk_physical) / SCALE.std + SCALE.rest_z
    return torch.cat([torch.zeros(len(walk), 21), walk], dim=1)


def test_a_window_moves_when_any_walking_value_reaches_the_dead_zone() -> None:
    target = _targets([[0, 0, 0], [MOVING * 0.9, 0, 0], [MOVING * 1.01, 0, 0], [0, -0.3, 0], [0, 0, -0.06]])
    assert SCALE.moving(target).tolist() == [False, False, True, True, True]


def test_standing_windows_leave_the_walking_values_free_and_teach_the_logit() -> None:
    target = _targets([[0, 0, 0], [0.7, 0.1, 0]])  # standing, moving
    raw = torch.cat([target, torch.tensor([[-3.0], [3.0]])], dim=1)
    base = decision_loss(raw, target, None, walk=SCALE)
    free = raw.clone()
    free[0, 21:24] += 5.0  # the standing window's walking values
    assert torch.allclose(decision_loss(free, target, None, walk=SCALE), base)
    taught = raw.clone()
    taught[1, 21] += 0.5  # the moving window's forward value
    assert decision_loss(taught, target, None, walk=SCALE) > base
    wrong = raw.clone()
    wrong[:, 24] *= -1  # both logits on the wrong side: BCE softplus(3) instead of softplus(-3)
    assert torch.allclose(decision_loss(wrong, target, None, walk=SCALE) - base, torch.tensor(3.0 / 25))


def test_on_moving_windows_it_is_the_plain_loss_plus_the_logit() -> None:
    torch.manual_seed(0)
    target = _targets([[0.6, 0, 0], [0.9, -0.2, 0], [0.5, 0.3, 0]])
    target[:, :21] = torch.randn(3, 21)
    pred = target + 0.3 * torch.randn(3, 24)
    raw = torch.cat([pred, torch.full((3, 1), 40.0)], dim=1)  # certain: BCE ~0
    weights = torch.tensor([0.5, 1.0, 1.5])
    expected = weighted_loss(pred, target, weights, loss="l1") * 24 / 25
    assert torch.allclose(decision_loss(raw, target, weights, walk=SCALE, loss="l1"), expected)
    heavier = weighted_loss(pred, target, weights, loss="l1", walk_weight=4.0) * 24 / 25
    assert not torch.allclose(heavier, expected)
    assert torch.allclose(decision_loss(raw, target, weights, walk=SCALE, loss="l1", walk_weight=4.0), heavier)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_dataset(tmp_path_factory.mktemp("data") / "ds")


def test_training_stores_the_standing_z_scores_and_the_checkpoint_decides(dataset: Path, tmp_path: Path) -> None:
    base = tiny_config(dataset, tmp_path / "run", batch_size=16)
    config = base.replace(model=base.model.__class__(**{**base.model.__dict__, "walk_decision": True}))
    loaded = load_checkpoint(train(config) / "epoch_0")
    assert loaded.model.config.walk_decision
    rest_z = WalkScale.from_stats(loaded.stats, ERGOCUB).rest_z
    assert rest_z.abs().max() > 0.1  # the tiny data's walking values are not centred on 0
    assert torch.equal(loaded.model.walk_rest_z, rest_z)
    with torch.no_grad():
        out = loaded.model(torch.rand(2, 4, 3, 64, 64), torch.rand(2, 4, 1, 64, 64), torch.randn(2, 4, 32))
    assert out.shape == (2, 24)
