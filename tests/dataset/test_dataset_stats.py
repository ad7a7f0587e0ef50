from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from xbg.dataset import Dataset, NormStats, compute_stats
from xbg.dataset.stats import state_array
from xbg.spec import ERGOCUB
from xbg.spec.errors import DataError


def test_stats_equal_numpy_over_all_training_frames(tmp_path: Path, make_episode) -> None:
    make_episode(tmp_path, "a", 50)
    make_episode(tmp_path, "b", 70)
    make_episode(tmp_path, "c", 10)
    ds = Dataset(tmp_path)
    train = [ds.episode("a"), ds.episode("b")]
    stats = compute_stats(train, ERGOCUB)
    x = np.concatenate([state_array(e) for e in train])
    np.testing.assert_allclose(stats.mean, x.mean(0), atol=1e-9)
    std = x.std(0, ddof=1)
    floor = np.array([0.01 if n.startswith("joint_pos/") else 0.05 if n.startswith("walk/") else 0.0
                      for n in ERGOCUB.state_names])  # fmt: skip
    np.testing.assert_allclose(stats.std, np.maximum(np.where(std <= 1e-6, 1.0, std), floor), rtol=1e-7)
    assert stats.n_frames == 120 and stats.episodes == ("a", "b")  # "c" (validation) excluded
    # walking goal is constant 0 in these frames: centred, not divided by ~0
    assert stats.constant == ("walk/forward", "walk/yaw_rate", "walk/lateral")
    z = stats.state(x)
    assert np.isfinite(z).all() and abs(z[:, :29].mean()) < 1e-5


def test_a_joint_that_barely_moves_is_scaled_by_the_floor(tmp_path: Path, make_episode) -> None:
    """Servo jitter of 1e-4 rad must not become errors of order 1 in the z-scored loss."""
    make_episode(tmp_path, "a", 20)  # joints drift 1 mrad a frame: std 0.006 rad
    ds = Dataset(tmp_path)
    raw = state_array(ds.episode("a")).std(0, ddof=1)
    stats = compute_stats(ds.episodes, ERGOCUB)
    joints = [i for i, n in enumerate(ERGOCUB.state_names) if n.startswith("joint_pos/")]
    assert all(0.005 < raw[i] < 0.01 for i in joints)
    assert all(stats.std[i] == 0.01 for i in joints)
    currents = [i for i, n in enumerate(ERGOCUB.state_names) if n.startswith("current/")]
    assert all(stats.std[i] == raw[i] for i in currents if raw[i] > 1e-6)  # inputs only: no floor


def test_stats_json_round_trip_and_name_check(tmp_path: Path, make_episode) -> None:
    make_episode(tmp_path, "a", 20)
    stats = compute_stats(Dataset(tmp_path).episodes, ERGOCUB)
    stats.save(tmp_path / "stats.json")
    again = NormStats.load(tmp_path / "stats.json")
    np.testing.assert_array_equal(again.mean, stats.mean)
    assert again.digest() == stats.digest()
    again.check_names(ERGOCUB.state_names, source="x")
    with pytest.raises(DataError, match="names do not match"):
        again.check_names(ERGOCUB.state_names[::-1], source="x")
    bad = stats.to_json()
    del bad["std"]
    with pytest.raises(DataError, match="missing key 'std'"):
        NormStats.from_json(bad)
    bad = stats.to_json() | {"std": [0.0] * 32}
    with pytest.raises(DataError, match="std > 1e-6"):
        NormStats.from_json(bad)
