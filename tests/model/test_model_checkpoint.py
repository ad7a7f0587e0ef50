"""Checkpoint directories: round trip, manifest integrity, pickle refusal, name checks."""

from __future__ import annotations

import json
import pickle
from pathlib import Path

import numpy as np
import pytest
import torch

from xbg.dataset.stats import NormStats
from xbg.model.checkpoint import MODEL_FILE, load_checkpoint, save_checkpoint
from xbg.model.config import model_preset
from xbg.model.manifest import MANIFEST, write_dir_atomic
from xbg.model.xbg_net import XBGNet
from xbg.spec.errors import CheckpointError
from xbg.spec.robot import ERGOCUB, ICUB_SIM


def _stats() -> NormStats:
    n = ERGOCUB.state_dim
    return NormStats(names=ERGOCUB.state_names, mean=np.linspace(-1, 1, n), std=np.linspace(0.5, 2, n),
                     n_frames=100, episodes=("ep0",))


def _save(tmp_path: Path, *, chunk_steps: int = 1, behaviour_classes: int = 0) -> tuple[XBGNet, Path]:
    torch.manual_seed(0)
    model = XBGNet(model_preset("small", variant="depth", chunk_steps=chunk_steps, behaviour_classes=behaviour_classes))
    path = save_checkpoint(tmp_path / "ckpt", model, stats=_stats(), spec=ERGOCUB, epoch=3,
                           train_episodes=["ep0"], val_episodes=["ep1"], summary={"val_loss": 0.5})
    return model, path


@pytest.mark.parametrize(("chunk_steps", "behaviour_classes"), [(1, 0), (10, 7)])
def test_save_load_gives_identical_outputs(tmp_path: Path, chunk_steps: int, behaviour_classes: int) -> None:
    model, path = _save(tmp_path, chunk_steps=chunk_steps, behaviour_classes=behaviour_classes)
    loaded = load_checkpoint(path, expected_spec=ERGOCUB)
    assert not loaded.model.training
    model.eval()
    depth, state = torch.rand(2, 4, 1, 96, 96), torch.randn(2, 4, 32)
    with torch.no_grad():
        got, want = loaded.model(None, depth, state), model(None, depth, state)
    assert got.chunk.shape == (2, chunk_steps, 24) and torch.equal(got.chunk, want.chunk)
    assert (got.behaviour is None) is (behaviour_classes == 0)
    if behaviour_classes:
        assert torch.equal(got.behaviour, want.behaviour)
    assert loaded.config == model.config
    assert loaded.stats.digest() == _stats().digest()
    assert loaded.info["epoch"] == 3 and loaded.info["output_names"] == list(ERGOCUB.target_names)


def test_flipped_byte_is_caught(tmp_path: Path) -> None:
    _, path = _save(tmp_path)
    data = bytearray((path / MODEL_FILE).read_bytes())
    data[len(data) // 2] ^= 0x01
    (path / MODEL_FILE).write_bytes(bytes(data))
    with pytest.raises(CheckpointError, match="sha256"):
        load_checkpoint(path)


def test_truncated_file_is_caught(tmp_path: Path) -> None:
    _, path = _save(tmp_path)
    data = (path / MODEL_FILE).read_bytes()
    (path / MODEL_FILE).write_bytes(data[:-10])
    with pytest.raises(CheckpointError, match="truncated"):
        load_checkpoint(path)


def test_missing_file_is_caught(tmp_path: Path) -> None:
    _, path = _save(tmp_path)
    (path / MODEL_FILE).unlink()
    with pytest.raises(CheckpointError, match="missing"):
        load_checkpoint(path)


class _Payload:
    """Unpickling this creates a marker file: proof that the loader executed a pickle."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self) -> tuple[object, tuple[str, str]]:
        return (open, (str(self.marker), "w"))


def test_pickle_in_place_of_safetensors_is_refused_and_never_run(tmp_path: Path) -> None:
    _, path = _save(tmp_path)
    marker = tmp_path / "pwned"
    files = {name: (path / name).read_bytes() for name in ("checkpoint.json",)}
    files[MODEL_FILE] = pickle.dumps(_Payload(marker))
    # A consistent manifest: the attacker controls the whole directory.
    write_dir_atomic(path, files)
    with pytest.raises(CheckpointError, match="pickle"):
        load_checkpoint(path)
    # A torch.save zip is refused as well.
    torch_file = tmp_path / "t.pt"
    torch.save({"x": _Payload(marker)}, torch_file)
    files[MODEL_FILE] = torch_file.read_bytes()
    write_dir_atomic(path, files)
    with pytest.raises(CheckpointError, match="pickle"):
        load_checkpoint(path)
    assert not marker.exists()


def test_robot_name_mismatch_is_an_error(tmp_path: Path) -> None:
    _, path = _save(tmp_path)
    with pytest.raises(CheckpointError, match="robot"):
        load_checkpoint(path, expected_spec=ICUB_SIM)


def test_mismatched_normaliser_names_are_an_error(tmp_path: Path) -> None:
    _, path = _save(tmp_path)
    info = json.loads((path / "checkpoint.json").read_text())
    info["stats"]["names"][0] = "current/something_else"
    files = {MODEL_FILE: (path / MODEL_FILE).read_bytes(), "checkpoint.json": json.dumps(info).encode()}
    write_dir_atomic(path, files)
    with pytest.raises(CheckpointError, match="stats.names"):
        load_checkpoint(path)


def test_non_finite_weights_are_refused(tmp_path: Path) -> None:
    model, path = _save(tmp_path)
    with torch.no_grad():
        model.head[1].weight[0, 0] = float("nan")
    save_checkpoint(path, model, stats=_stats(), spec=ERGOCUB, epoch=0, train_episodes=[], val_episodes=[], summary={})
    with pytest.raises(CheckpointError, match="NaN"):
        load_checkpoint(path)


def test_atomic_replace_leaves_no_temporaries(tmp_path: Path) -> None:
    _, path = _save(tmp_path)
    _save(tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ckpt"]
    assert (path / MANIFEST).is_file()


def test_degenerate_normaliser_std_is_an_error(tmp_path: Path) -> None:
    _, path = _save(tmp_path)
    info = json.loads((path / "checkpoint.json").read_text())
    info["stats"]["std"][3] = 0.0
    files = {MODEL_FILE: (path / MODEL_FILE).read_bytes(), "checkpoint.json": json.dumps(info).encode()}
    write_dir_atomic(path, files)
    with pytest.raises(CheckpointError, match="statistics"):
        load_checkpoint(path)


def test_a_replaced_directory_is_never_missing_and_a_killed_writers_leftovers_go(tmp_path: Path) -> None:
    import threading

    from xbg.model.manifest import write_dir_atomic

    final = tmp_path / "last"
    write_dir_atomic(final, {"a.bin": b"0"})
    missing, stop = [], threading.Event()

    def watch() -> None:
        while not stop.is_set():
            if not final.exists():
                missing.append(1)

    watcher = threading.Thread(target=watch)
    watcher.start()
    for k in range(200):
        write_dir_atomic(final, {"a.bin": str(k).encode()})
    stop.set()
    watcher.join()
    assert not missing and (final / "a.bin").read_bytes() == b"199"
    # What a writer killed mid-save leaves (its pid no longer runs) is removed by the next save.
    dead = tmp_path / ".last.999999999.abc.tmp"
    dead.mkdir()
    (tmp_path / ".last.999999999.old").mkdir()
    write_dir_atomic(final, {"a.bin": b"x"})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["last"]


def test_without_an_atomic_swap_a_directory_is_still_replaced_whole(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from xbg.model import manifest

    monkeypatch.setattr(manifest, "_exchange", lambda a, b: False)  # a system without renameat2
    manifest.write_dir_atomic(tmp_path / "last", {"a.bin": b"old", "b.bin": b"gone"})
    manifest.write_dir_atomic(tmp_path / "last", {"a.bin": b"new"})
    assert sorted(p.name for p in (tmp_path / "last").iterdir()) == ["a.bin", "manifest.json"]
    assert (tmp_path / "last" / "a.bin").read_bytes() == b"new" and sorted(p.name for p in tmp_path.iterdir()) == ["last"]
