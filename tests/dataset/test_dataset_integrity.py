"""Nothing silent: a deleted, truncated or rewritten chunk, a field of another length or a NaN
written behind the writer's back is an error naming the episode and the field, never zeros."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import zarr

from xbg.cli.main import main
from xbg.dataset import Dataset
from xbg.dataset.stats import state_array
from xbg.spec.errors import DataError


def _chunks(episode: Path, field: str) -> list[Path]:
    return sorted(p for p in (episode / "frames.zarr" / field).rglob("*") if p.is_file() and p.name != "zarr.json")


@pytest.fixture
def episode(tmp_path: Path, make_episode) -> Path:
    make_episode(tmp_path, "ep", 300)
    return tmp_path / "episodes" / "ep"


def test_an_episode_carries_an_integrity_record_of_every_stored_file(episode: Path) -> None:
    record = json.loads((episode / "integrity.json").read_text())
    stored = {str(p.relative_to(episode / "frames.zarr")) for p in (episode / "frames.zarr").rglob("*") if p.is_file()}
    assert record["format"] == "xbg-integrity-1" and set(record["files"]) == stored
    assert set(record["lengths"].values()) == {300}
    assert Dataset(episode.parents[1]).episode("ep").verify(checksums=True) == []


def test_a_deleted_chunk_is_refused_on_opening_not_read_as_zeros(episode: Path) -> None:
    _chunks(episode, "joint_pos_rad")[-1].unlink()
    ep = Dataset(episode.parents[1]).episode("ep")
    with pytest.raises(DataError, match=r"integrity record: joint_pos_rad/c/.*: missing \(field 'joint_pos_rad'\)"):
        ep.load("joint_pos_rad")


def test_a_rewritten_chunk_of_the_same_size_is_found_by_the_checksums(episode: Path, capsys: pytest.CaptureFixture[str]) -> None:
    chunk = _chunks(episode, "rgb")[0]
    data = bytearray(chunk.read_bytes())
    data[len(data) // 2] ^= 0xFF
    chunk.write_bytes(bytes(data))
    ep = Dataset(episode.parents[1]).episode("ep")
    assert ep.verify() == []  # opening checks sizes only: cheap
    assert ep.verify(checksums=True) == [f"{chunk.relative_to(episode / 'frames.zarr')}: contents changed since written (sha256; field 'rgb')"]
    assert main(["inspect", str(episode.parents[1]), "--verify"]) == 2
    out = capsys.readouterr()
    assert "0 of 1 episodes verified, 1 damaged" in out.out and "ep: rgb/" in out.err


def test_a_field_of_another_length_is_refused_by_name(episode: Path) -> None:
    arr = zarr.open_array(episode / "frames.zarr" / "walk_goal", mode="r+")
    arr.resize((250, *arr.shape[1:]))
    (episode / "integrity.json").unlink()  # as an older xbg wrote it: no record, the length is still checked
    ep = Dataset(episode.parents[1]).episode("ep")
    with pytest.raises(DataError, match=r"field 'walk_goal': has 250 frames, the episode 300"):
        state_array(ep)


def test_a_nan_written_behind_the_writer_is_refused_with_its_frame(episode: Path) -> None:
    (episode / "integrity.json").unlink()
    arr = zarr.open_array(episode / "frames.zarr" / "joint_pos_rad", mode="r+")
    arr[123, 4] = np.nan
    with pytest.raises(DataError, match=r"frame 123, field 'joint_pos_rad': non-finite value"):
        state_array(Dataset(episode.parents[1]).episode("ep"))
