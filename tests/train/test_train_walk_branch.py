"""A walking branch in training: the rest trains exactly as without it; the checkpoint keeps both heads."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest
import torch
from safetensors.torch import load_file

from tests.train.train_tiny_data import make_dataset, tiny_config
from xbg.model.checkpoint import load_checkpoint
from xbg.train.config import TrainConfig
from xbg.train.loop import train


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_dataset(tmp_path_factory.mktemp("data") / "ds")


def _config(dataset: Path, out: Path, *, walk_branch: bool, **changes: object) -> TrainConfig:
    base = tiny_config(dataset, out, **{"batch_size": 16, "max_steps": 3, **changes})
    assert base.model.drop_rate > 0  # the branch's dropout must not move the first head's masks
    return base.replace(model=replace(base.model, chunk_steps=2, walk_branch=walk_branch))


def test_the_branch_leaves_the_rest_of_training_bit_for_bit_unchanged(dataset: Path, tmp_path: Path) -> None:
    plain = load_file(str(train(_config(dataset, tmp_path / "plain", walk_branch=False)) / "last" / "model.safetensors"))
    run = train(_config(dataset, tmp_path / "branch", walk_branch=True))
    branched = load_file(str(run / "last" / "model.safetensors"))
    assert set(branched) - set(plain) and all(k.startswith(("walk_lstm.", "walk_head.")) for k in set(branched) - set(plain))
    for name, weight in plain.items():  # the encoder and the first head: bit for bit
        assert torch.equal(branched[name], weight), name
    assert not torch.equal(branched["walk_head.3.weight"], plain["head.3.weight"])  # it started as a copy
    loaded = load_checkpoint(run / "last")
    assert loaded.model.config.walk_branch
    depth, state = torch.rand(2, 4, 1, 64, 64), torch.randn(2, 4, 32)
    with torch.no_grad():
        both = loaded.model(torch.rand(2, 4, 3, 64, 64), depth, state, raw=True, branches=True)
    assert both.shape == (2, 2, 2, 24) and not torch.equal(both[:, 0], both[:, 1])


def test_a_resumed_branch_run_equals_an_uninterrupted_one(dataset: Path, tmp_path: Path) -> None:
    # 2 epochs of 3 steps: the resume crosses an epoch end; the branch's dropout generator resumes too.
    straight = train(_config(dataset, tmp_path / "a", walk_branch=True, max_steps=4, epochs=2, batch_size=24))
    train(_config(dataset, tmp_path / "b", walk_branch=True, max_steps=2, epochs=2, batch_size=24))
    resumed = train(_config(dataset, tmp_path / "b", walk_branch=True, max_steps=4, epochs=2, batch_size=24),
                    resume=True)
    a, b = (load_file(str(r / "last" / "model.safetensors")) for r in (straight, resumed))
    assert a.keys() == b.keys()
    for key in a:
        assert torch.allclose(a[key], b[key], atol=1e-6, rtol=0), key


def test_walk_branch_weight_must_be_positive() -> None:
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError, match="walk_branch_weight must be > 0"):
            TrainConfig(walk_branch_weight=bad)
