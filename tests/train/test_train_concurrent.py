"""``train_concurrently``: each training equals the same config trained alone on as many threads."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from train_tiny_data import make_dataset, tiny_config
from xbg.train.concurrent import epochs_done, train_concurrently
from xbg.train.loop import TrainingError, train


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_dataset(tmp_path_factory.mktemp("data") / "ds")


@pytest.mark.slow
def test_trainings_side_by_side_equal_each_one_alone(dataset: Path, tmp_path: Path) -> None:
    configs = [tiny_config(dataset, tmp_path / "side" / name, seed=seed, epochs=2, walk_weight=w)
               for name, seed, w in (("a", 0, 1.0), ("b", 0, 4.0), ("c", 1, 1.0))]  # fmt: skip
    runs = train_concurrently(configs, workers=2, progress=False)  # 3 on 2 processes: one waits its turn
    assert runs == [Path(c.out) for c in configs] and epochs_done(configs) == 6
    assert torch.get_num_threads() == 1  # the tests' fixture: so each worker trains on one thread as well
    for config in configs:
        alone = train(config.replace(out=str(tmp_path / "alone" / Path(config.out).name)))
        for epoch in ("epoch_0", "epoch_1"):
            side = (Path(config.out) / epoch / "model.safetensors").read_bytes()
            assert side == (alone / epoch / "model.safetensors").read_bytes(), (config.out, epoch)
    # The configs differ, so equality is not of three identical trainings.
    weights = {(Path(c.out) / "epoch_1" / "model.safetensors").read_bytes() for c in configs}
    assert len(weights) == 3


def test_a_failed_training_is_named_and_the_others_keep_their_epochs(dataset: Path, tmp_path: Path) -> None:
    good = tiny_config(dataset, tmp_path / "good")
    bad = tiny_config(tmp_path / "no-such-dataset", tmp_path / "bad")
    with pytest.raises(TrainingError, match=r"training into .*bad failed"):
        train_concurrently([bad, good], workers=2, progress=False)
    assert (tmp_path / "good" / "epoch_0" / "model.safetensors").is_file()
    with pytest.raises(ValueError, match="workers"):
        train_concurrently([good], workers=0)

