"""FI-28..FI-30 through the runner: corrupted, pickle-laden or mismatched checkpoints refuse to start."""

from __future__ import annotations

import os
import pickle
from pathlib import Path

import pytest

from rt_helpers import SPEC, tiny_model, tiny_stats
from xbg.model.checkpoint import INFO_FILE, MODEL_FILE, save_checkpoint
from xbg.model.manifest import write_dir_atomic
from xbg.runtime.runner import PolicyRunner
from xbg.spec.errors import CheckpointError
from xbg.spec.robot import ERGOCUB


def _save(tmp_path: Path) -> Path:
    return save_checkpoint(tmp_path / "ckpt", tiny_model(variant="depth"), stats=tiny_stats(), spec=SPEC, epoch=1,
                           train_episodes=["a"], val_episodes=["b"], summary={})


class _Payload:
    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self) -> tuple[object, tuple[str]]:
        return (os.system, (f"touch {self.marker}",))


def test_valid_checkpoint_loads_and_runs(tmp_path: Path) -> None:
    runner = PolicyRunner.from_checkpoint(_save(tmp_path), spec=SPEC)
    assert runner.image_size == 32 and runner.cached_frames == 0


def test_runner_streams_with_the_window_geometry_recorded_at_training(tmp_path: Path) -> None:
    window = {"steps": 4, "stride": 2, "lookahead_steps": 3, "depth_clamp_mm": 3000.0}
    path = save_checkpoint(tmp_path / "ckpt", tiny_model(variant="depth"), stats=tiny_stats(), spec=SPEC, epoch=1,
                           train_episodes=["a"], val_episodes=["b"], summary={}, window=window)  # fmt: skip
    runner = PolicyRunner.from_checkpoint(path, spec=SPEC)
    assert (runner.window.steps, runner.window.stride, runner.window.depth_clamp_mm) == (4, 2, 3000.0)
    assert runner.frames_needed == 7
    legacy = PolicyRunner.from_checkpoint(_save(tmp_path / "old"), spec=SPEC)  # written without a window
    assert legacy.window.steps == 16 and legacy.window.stride == 3


def test_pickle_payload_with_a_valid_manifest_is_refused_and_never_runs(tmp_path: Path) -> None:
    path = _save(tmp_path)
    marker = tmp_path / "pwned"
    files = {MODEL_FILE: pickle.dumps(_Payload(marker)), INFO_FILE: (path / INFO_FILE).read_bytes()}
    write_dir_atomic(path, files)  # the manifest matches: only the pickle check can catch it
    with pytest.raises(CheckpointError, match="pickle"):
        PolicyRunner.from_checkpoint(path, spec=SPEC)
    assert not marker.exists()


@pytest.mark.parametrize("damage", ["flip", "truncate", "missing_info"])
def test_corrupted_checkpoint_is_refused(tmp_path: Path, damage: str) -> None:
    path = _save(tmp_path)
    weights = path / MODEL_FILE
    data = bytearray(weights.read_bytes())
    if damage == "flip":
        data[len(data) // 2] ^= 0x40
        weights.write_bytes(bytes(data))
    elif damage == "truncate":
        weights.write_bytes(bytes(data[: len(data) // 3]))
    else:
        (path / INFO_FILE).unlink()
    with pytest.raises(CheckpointError):
        PolicyRunner.from_checkpoint(path, spec=SPEC)


def test_checkpoint_for_another_robot_is_refused(tmp_path: Path) -> None:
    with pytest.raises(CheckpointError, match="robot"):
        PolicyRunner.from_checkpoint(_save(tmp_path), spec=ERGOCUB)


def test_swapped_stats_are_refused(tmp_path: Path) -> None:
    import json

    path = _save(tmp_path)
    info = json.loads((path / INFO_FILE).read_text())
    info["stats"]["names"] = list(reversed(info["stats"]["names"]))
    write_dir_atomic(path, {MODEL_FILE: (path / MODEL_FILE).read_bytes(), INFO_FILE: json.dumps(info).encode()})
    with pytest.raises(CheckpointError, match="names"):
        PolicyRunner.from_checkpoint(path, spec=SPEC)
