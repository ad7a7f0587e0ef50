"""Action chunks in training: targets at every horizon, a loss per horizon, a checkpoint that streams."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch

from tests.train.train_tiny_data import make_dataset, tiny_config
from xbg.dataset import Dataset, compute_stats
from xbg.model.checkpoint import load_checkpoint
from xbg.train.batch import distinct_frames
from xbg.train.keyframes import horizon_weights, keyframe_weights
from xbg.train.loss import chunk_loss, weighted_loss
from xbg.train.loop import train
from xbg.windows.dataset import WindowConfig, WindowDataset


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_dataset(tmp_path_factory.mktemp("data") / "ds")


def test_chunk_targets_are_the_targets_of_each_horizon(dataset: Path) -> None:
    ds = Dataset(dataset)
    ids = [ep.episode_id for ep in ds.episodes]
    stats = compute_stats([ds.episode(e) for e in ids], ds.spec)
    geometry = WindowConfig(steps=4, stride=2, lookahead_steps=3)
    chunked = WindowDataset(ds, ids, stats, geometry, chunk_steps=3)
    assert chunked.chunk_lookaheads.tolist() == [1, 2, 3]
    for k, steps in enumerate(chunked.chunk_lookaheads):
        single = WindowDataset(ds, ids, stats, replace(geometry, lookahead_steps=int(steps)))
        rows = {tuple(r): i for i, r in enumerate(single.index.tolist())}
        for i in (0, len(chunked) // 2, len(chunked) - 1):  # every chunk window is also a window of each horizon
            item = chunked[i]
            assert item["target"].shape == (3, 24)
            assert torch.equal(item["target"][k], single[rows[tuple(chunked.index[i].tolist())]]["target"][0])
    one = WindowDataset(ds, ids, stats, geometry)
    assert one[0]["target"].shape == (1, 24) and torch.equal(chunked[0]["target"][-1], one[0]["target"][0])
    picks = [0, 5, 6, 7, len(chunked) - 1]
    collated = {key: torch.stack([chunked[i][key] for i in picks]) for key in chunked[0]}
    assert torch.equal(chunked.distinct_batch(picks)["target"], distinct_frames(collated)[0]["target"])
    with pytest.raises(ValueError, match="chunk_steps"):
        WindowDataset(ds, ids, stats, geometry, chunk_steps=4)


def test_chunk_loss_is_the_mean_of_each_horizons_weighted_loss() -> None:
    torch.manual_seed(0)
    state, target, pred = torch.randn(5, 4, 30), torch.randn(5, 2, 22), torch.randn(5, 2, 22)
    lookaheads = [3, 4]
    expected = sum(
        weighted_loss(pred[:, k], target[:, k],
                      keyframe_weights(state, target[:, k], n_currents=8, lookahead_steps=s, strength=1.0))
        for k, s in enumerate(lookaheads)
    ) / 2  # fmt: skip
    weights = horizon_weights(state, target, lookaheads=lookaheads, n_currents=8, strength=1.0)
    assert weights is not None and weights.shape == (5, 2)
    assert torch.allclose(chunk_loss(pred, target, weights), expected)
    assert horizon_weights(state, target, lookaheads=lookaheads, n_currents=8, strength=0.0) is None
    # One horizon (the paper's one output): exactly its weighted loss, bit for bit.
    w = keyframe_weights(state, target[:, 1], n_currents=8, lookahead_steps=4, strength=1.0)
    assert torch.equal(chunk_loss(pred[:, 1:], target[:, 1:], w[:, None]), weighted_loss(pred[:, 1], target[:, 1], w))


def test_a_chunk_network_trains_saves_and_loads_with_its_chunk(dataset: Path, tmp_path: Path) -> None:
    base = tiny_config(dataset, tmp_path / "run", batch_size=16)
    config = base.replace(model=replace(base.model, chunk_steps=2))
    loaded = load_checkpoint(train(config) / "epoch_0")
    assert loaded.model.config.chunk_steps == 2
    torch.manual_seed(0)
    rgb, depth, state = torch.rand(2, 4, 3, 64, 64), torch.rand(2, 4, 1, 64, 64), torch.randn(2, 4, 32)
    with torch.no_grad():
        out = loaded.model(rgb, depth, state)
    assert out.chunk.shape == (2, 2, 24)
    assert np.isfinite(loaded.info["summary"]["val_loss"])
