"""``train_concurrently``: each training equals the same config trained alone on as many threads."""

from __future__ import annotations

import multiprocessing
import os
import signal
import threading
import time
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


def test_a_failed_training_is_named_and_stops_the_others(dataset: Path, tmp_path: Path) -> None:
    good = tiny_config(dataset, tmp_path / "good", epochs=200)  # far longer than the test
    bad = tiny_config(tmp_path / "no-such-dataset", tmp_path / "bad")
    start = time.monotonic()
    with pytest.raises(TrainingError, match=r"training into .*bad failed: Traceback") as error:
        train_concurrently([bad, good], workers=2, progress=False)
    assert "no-such-dataset" in str(error.value)  # the child's own error, with its traceback
    assert f"stopped: {good.out}" in str(error.value)
    assert time.monotonic() - start < 120  # not the 200 epochs of the good one
    assert not [c for c in multiprocessing.active_children() if c.name.startswith("xbg-train")]
    with pytest.raises(ValueError, match="workers"):
        train_concurrently([good], workers=0)


@pytest.mark.slow
def test_a_killed_training_process_stops_the_run_with_an_error(dataset: Path, tmp_path: Path) -> None:
    configs = [tiny_config(dataset, tmp_path / name, epochs=200) for name in ("a", "b")]  # far longer than the test
    errors: list[BaseException] = []

    def run() -> None:
        try:
            train_concurrently(configs, workers=2, progress=False)
        except BaseException as e:  # noqa: BLE001 - handed to the test thread
            errors.append(e)

    thread = threading.Thread(target=run)
    thread.start()
    deadline = time.monotonic() + 120
    while not all((Path(c.out) / "epoch_0" / "checkpoint.json").is_file() for c in configs):
        assert time.monotonic() < deadline, "the trainings did not write their first epochs"
        time.sleep(0.2)
    ours = {c.name: c.pid for c in multiprocessing.active_children() if c.name.startswith("xbg-train")}
    assert sorted(ours) == ["xbg-train-0", "xbg-train-1"]
    os.kill(ours["xbg-train-0"], signal.SIGKILL)  # as the kernel's OOM killer would
    thread.join(timeout=60)
    assert not thread.is_alive(), "the run did not notice its killed training process"
    assert len(errors) == 1 and isinstance(errors[0], TrainingError)
    assert f"training into {configs[0].out} failed: its process exited with code -9" in str(errors[0])
    assert f"stopped: {configs[1].out}" in str(errors[0])
    assert not [c for c in multiprocessing.active_children() if c.name.startswith("xbg-train")]
    assert epochs_done(configs) >= 2  # the epochs written are kept
