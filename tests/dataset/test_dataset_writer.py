from __future__ import annotations

import json
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from dataset_frames import frames

from xbg.dataset import Dataset, EpisodeWriter, FrameField, create_dataset
from xbg.dataset.schema import IMAGE_CHUNK_FRAMES, SCHEMA_VERSION, SHARD_FRAMES
from xbg.spec import ERGOCUB, ICUB_SIM
from xbg.spec.errors import DataError


def test_round_trip_is_bit_exact_across_shards(tmp_path: Path) -> None:
    n = SHARD_FRAMES * 2 + 37  # several full shards and a partial one
    src = frames(n)
    create_dataset(tmp_path, ERGOCUB, image_size=16)
    with EpisodeWriter(tmp_path, "ep", spec=ERGOCUB, meta={"behaviour": "walk"}) as w:
        w.append_many({k: v[:10] for k, v in src.items()})  # batches of uneven sizes
        for i in range(10, 20):
            w.append(**{k: v[i] for k, v in src.items()})
        w.append_many({k: v[20:] for k, v in src.items()})
    ep = Dataset(tmp_path).episode("ep")
    assert ep.n_frames == n and ep.meta["behaviour"] == "walk" and ep.meta["schema_version"] == SCHEMA_VERSION
    for name, value in src.items():
        stored = ep.load(name)
        np.testing.assert_array_equal(stored, value.astype(stored.dtype))
    assert ep["rgb"].dtype == np.uint8 and ep["depth_mm"].dtype == np.uint16
    assert ep.load("behaviour_id").tolist() == [-1] * n and ep.load("segment").max() == 0


def test_extra_fields_store_simulator_state(tmp_path: Path) -> None:
    create_dataset(tmp_path, ICUB_SIM, image_size=16)
    extra = {"sim_qpos": FrameField(name="sim_qpos", dtype="float64", shape=(5,), unit="mixed", doc="qpos")}
    src = frames(12) | {"sim_qpos": np.arange(60, dtype=np.float64).reshape(12, 5)}
    with EpisodeWriter(tmp_path, "sim0", spec=ICUB_SIM, extra_fields=extra) as w:
        w.append_many(src)
    ep = Dataset(tmp_path).episode("sim0")
    np.testing.assert_array_equal(ep.load("sim_qpos"), src["sim_qpos"])
    assert ep.meta["extra_fields"]["sim_qpos"]["shape"] == [5]


@pytest.mark.parametrize(
    ("change", "match"),
    [
        (lambda f: f.update(rgb=f["rgb"][:, :8]), "per-frame shape"),
        (lambda f: f["joint_pos_rad"].__setitem__((3, 2), np.nan), "non-finite"),
        (lambda f: f.pop("walk_goal"), "missing fields"),
        (lambda f: f.update(extra=f["walk_goal"]), "unknown fields"),
        (lambda f: f.update(timestamp_s=f["timestamp_s"][:-1]), "different frame counts"),
    ],
)
def test_bad_frames_are_refused_by_name(tmp_path: Path, change, match: str) -> None:
    create_dataset(tmp_path, ERGOCUB, image_size=16)
    src = frames(5)
    change(src)
    w = EpisodeWriter(tmp_path, "bad", spec=ERGOCUB)
    with pytest.raises(DataError, match=match):
        w.append_many(src)
    w.abort()
    assert len(Dataset(tmp_path)) == 0 and not Dataset(tmp_path).unfinished()


def test_non_monotonic_timestamps_never_become_an_episode(tmp_path: Path) -> None:
    create_dataset(tmp_path, ERGOCUB, image_size=16)
    src = frames(6)
    src["timestamp_s"][4] = src["timestamp_s"][2]
    w = EpisodeWriter(tmp_path, "bad", spec=ERGOCUB)
    w.append_many(src)
    with pytest.raises(DataError, match="frame 4.*not strictly increasing"):
        w.close()
    assert len(Dataset(tmp_path)) == 0


def test_exception_inside_writer_leaves_nothing(tmp_path: Path) -> None:
    create_dataset(tmp_path, ERGOCUB, image_size=16)
    with pytest.raises(RuntimeError):
        with EpisodeWriter(tmp_path, "ep", spec=ERGOCUB) as w:
            w.append_many(frames(150))
            raise RuntimeError("camera unplugged")
    assert len(Dataset(tmp_path)) == 0 and not Dataset(tmp_path).unfinished()


def test_episode_ids_are_unique_and_dataset_header_is_checked(tmp_path: Path, make_episode) -> None:
    make_episode(tmp_path, "ep", 3)
    with pytest.raises(DataError, match="already exists"):
        EpisodeWriter(tmp_path, "ep", spec=ERGOCUB)
    with pytest.raises(DataError, match="robot"):
        EpisodeWriter(tmp_path, "ep2", spec=ICUB_SIM)
    with pytest.raises(DataError, match="image_size"):
        create_dataset(tmp_path, ERGOCUB, image_size=32)
    header = json.loads((tmp_path / "dataset.json").read_text())
    header["schema_version"] = 99
    (tmp_path / "dataset.json").write_text(json.dumps(header))
    with pytest.raises(DataError, match="schema_version 99"):
        Dataset(tmp_path)


WRITER_SCRIPT = textwrap.dedent(
    """
    import sys, time
    sys.path.insert(0, {tests!r})
    from dataset_frames import frames
    from xbg.dataset import EpisodeWriter, create_dataset
    from xbg.spec import ERGOCUB
    root, ep_id = sys.argv[1], sys.argv[2]
    create_dataset(root, ERGOCUB, image_size=16)
    src = frames(400)
    w = EpisodeWriter(root, ep_id, spec=ERGOCUB)
    print("started", flush=True)
    for i in range(400):
        w.append(**{{k: v[i] for k, v in src.items()}})
        time.sleep(0.002)
    w.close()
    print("closed", flush=True)
    time.sleep(60)
    """
)


def test_sigkill_during_write_never_exposes_a_partial_episode(tmp_path: Path) -> None:
    script = tmp_path / "writer.py"
    script.write_text(WRITER_SCRIPT.format(tests=str(Path(__file__).parent)))
    root = tmp_path / "ds"
    rng = np.random.default_rng(0)
    for trial in range(4):
        proc = subprocess.Popen([sys.executable, str(script), str(root), f"ep{trial}"], stdout=subprocess.PIPE, text=True)
        assert proc.stdout is not None and proc.stdout.readline().strip() == "started"
        time.sleep(float(rng.uniform(0.05, 0.6)))  # somewhere inside the 400 appends
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        ds = Dataset(root)
        assert [e.episode_id for e in ds.episodes] == [f"ok{i}" for i in range(trial)]  # no killed one
        assert len(ds.unfinished()) == 1  # the killed writer's temp dir, not listed as an episode
        # The next writer removes the dead writer's leftovers and works.
        with EpisodeWriter(root, f"ok{trial}", spec=ERGOCUB) as w:
            w.append_many(frames(3))
        assert not Dataset(root).unfinished()
        assert Dataset(root).episode(f"ok{trial}").n_frames == 3


def test_sigkill_after_close_keeps_the_complete_episode(tmp_path: Path) -> None:
    script = tmp_path / "writer.py"
    script.write_text(WRITER_SCRIPT.format(tests=str(Path(__file__).parent)))
    root = tmp_path / "ds"
    proc = subprocess.Popen([sys.executable, str(script), str(root), "full"], stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    assert proc.stdout.readline().strip() == "started"
    assert proc.stdout.readline().strip() == "closed"
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    ep = Dataset(root).episode("full")
    assert ep.n_frames == 400
    np.testing.assert_array_equal(ep.load("timestamp_s"), frames(400)["timestamp_s"])


def test_images_are_chunked_per_20_frames_and_vectors_per_shard(tmp_path: Path) -> None:
    create_dataset(tmp_path, ERGOCUB, image_size=16)
    with EpisodeWriter(tmp_path, "ep", spec=ERGOCUB) as w:
        w.append_many(frames(SHARD_FRAMES + 5))
    ep = Dataset(tmp_path).episode("ep")
    for name in ep.fields():
        array = ep[name]
        if array.ndim >= 3:  # (T, H, W[, 3]) images
            assert array.chunks[0] == IMAGE_CHUNK_FRAMES, name
            assert array.shards is not None and array.shards[0] == SHARD_FRAMES, name
        else:
            assert array.chunks[0] == SHARD_FRAMES and array.shards is None, name


def test_a_linked_dataset_shows_the_sources_episodes_beside_its_own_and_leaves_the_source_alone(tmp_path: Path, make_episode) -> None:
    from xbg.dataset.writer import link_episodes

    make_episode(tmp_path / "src", "demo-0", 3)
    make_episode(tmp_path / "src", "demo-1", 4)
    view = link_episodes(tmp_path / "src", tmp_path / "view")
    make_episode(view, "own", 5)
    assert link_episodes(tmp_path / "src", view) == view  # again: the links are kept
    assert [(e.episode_id, e.n_frames) for e in Dataset(view)] == [("demo-0", 3), ("demo-1", 4), ("own", 5)]
    assert [e.episode_id for e in Dataset(tmp_path / "src")] == ["demo-0", "demo-1"]
    assert np.array_equal(Dataset(view).episode("demo-1").load("joint_pos_rad"),
                          Dataset(tmp_path / "src").episode("demo-1").load("joint_pos_rad"))  # fmt: skip
    make_episode(tmp_path / "src", "own", 2)  # the source now has an id the view holds for real
    with pytest.raises(DataError, match="episode own is already there and is not a link"):
        link_episodes(tmp_path / "src", view)
    make_episode(tmp_path / "small", "x", 2, size=8)
    with pytest.raises(DataError, match="image_size"):
        link_episodes(tmp_path / "small", view)


def test_inspect_shows_the_frame_rate_of_an_episode_without_a_sync_report(tmp_path: Path, make_episode, capsys) -> None:
    from xbg.cli.main import main

    make_episode(tmp_path, "sim-like", 31)  # frames() stamps 30 Hz; no sync report, as simulated episodes
    assert main(["inspect", str(tmp_path)]) == 0
    row = next(line for line in capsys.readouterr().out.splitlines() if line.startswith("sim-like"))
    assert row.split()[3] == "30.00"
