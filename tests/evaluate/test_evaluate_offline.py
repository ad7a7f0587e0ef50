"""Offline metrics on hand-made prediction/target arrays."""

from __future__ import annotations

import numpy as np
import pytest

from xbg.evaluate.offline import aggregate, episode_metrics, group_errors, onset_delay_s, target_groups, walk_agreement
from xbg.spec.robot import ERGOCUB

DT_S = 1 / 30


def test_groups_partition_the_target() -> None:
    groups = target_groups(ERGOCUB)
    every = np.sort(np.concatenate(list(groups.values())))
    assert every.tolist() == list(range(ERGOCUB.target_dim))
    assert len(groups["arms"]) == 14 and len(groups["head_torso"]) == 7 and len(groups["walk"]) == 3


def test_group_errors_isolate_the_group() -> None:
    target = np.zeros((50, 24))
    pred = target.copy()
    pred[:, target_groups(ERGOCUB)["head_torso"]] += 0.1
    errs = group_errors(pred, target, ERGOCUB)
    assert errs["head_torso"]["mae"] == pytest.approx(0.1)
    assert errs["head_torso"]["rmse"] == pytest.approx(0.1)
    assert errs["arms"]["mae"] == 0.0 and errs["walk"]["max"] == 0.0
    with pytest.raises(ValueError, match="shape"):
        group_errors(pred[:, :21], target[:, :21], ERGOCUB)


def test_walk_sign_agreement_uses_the_deadband() -> None:
    target = np.array([[0.5, 0.0, 0.0], [0.5, 0.0, 0.0], [0.0, -0.6, 0.0], [0.0, 0.0, 0.0]])
    pred = np.array([[0.4, 0.1, 0.0], [-0.3, 0.0, 0.0], [0.0, -0.3, 0.0], [0.1, 0.0, 0.0]])
    out = walk_agreement(pred, target)
    # forward: frame 0 agrees, 1 is backwards, 2 and 3 both below dead-band -> agree.
    assert out["sign_agreement"][0] == pytest.approx(3 / 4)
    assert out["moving_sign_agreement"][0] == pytest.approx(1 / 2)
    assert out["moving_sign_agreement"][1] == 1.0 and out["moving_sign_agreement"][2] is None
    assert out["mae"][0] == pytest.approx((0.1 + 0.8 + 0.0 + 0.1) / 4)


def _wave(n: int, start: int) -> np.ndarray:
    values = np.zeros((n, 24))
    arm = target_groups(ERGOCUB)["arms"][0]
    values[start:, arm] = 0.5
    return values


def test_onset_delay_sign_and_missing() -> None:
    target, late = _wave(90, 30), _wave(90, 45)
    assert onset_delay_s(late, target, ERGOCUB, dt_s=DT_S) == pytest.approx(0.5)
    assert onset_delay_s(target, late, ERGOCUB, dt_s=DT_S) == pytest.approx(-0.5)
    assert onset_delay_s(np.zeros((90, 24)), target, ERGOCUB, dt_s=DT_S) is None
    walking = np.zeros((90, 24))
    walking[60:, 21] = 0.5
    assert onset_delay_s(walking, target, ERGOCUB, dt_s=DT_S) == pytest.approx(1.0)


def test_aggregate_is_frame_weighted() -> None:
    rng = np.random.default_rng(0)
    a = rng.normal(size=(30, 24))
    b = rng.normal(size=(60, 24))
    ta, tb = np.zeros_like(a), np.zeros_like(b)
    agg = aggregate([episode_metrics(a, ta, ERGOCUB, dt_s=DT_S), episode_metrics(b, tb, ERGOCUB, dt_s=DT_S)])
    whole = group_errors(np.concatenate([a, b]), np.concatenate([ta, tb]), ERGOCUB)
    for group in ("arms", "head_torso", "walk"):
        assert agg["groups"][group]["mae"] == pytest.approx(whole[group]["mae"])
        assert agg["groups"][group]["rmse"] == pytest.approx(whole[group]["rmse"])
    assert agg["episodes"] == 2 and agg["frames"] == 90
