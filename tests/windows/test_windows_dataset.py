from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
import zarr

from xbg.dataset import Dataset, EpisodeWriter, compute_stats, create_dataset
from xbg.dataset.schema import RELABEL_AT_FIELD, relabel_target_field
from xbg.dataset.stats import state_array
from xbg.spec import ERGOCUB
from xbg.spec.errors import DataError
from xbg.windows.dataset import WindowConfig, WindowDataset, failed_demonstrations, image_bytes, read_frames, split_episodes


def _episode(root: Path, name: str, n: int, behaviour: str, gap_at: int | None = None,
             labels: tuple[np.ndarray, np.ndarray] | None = None, meta: dict[str, object] | None = None) -> None:
    """``labels``: (at (n,) bool, target (n, 10, 24)), written as a relabelled episode's branch labels."""
    k = np.arange(n)
    rgb = np.zeros((n, 8, 8, 3), np.uint8)
    rgb[..., 0] = (k % 256)[:, None, None]
    rgb[..., 1] = 7
    seg = np.zeros(n, np.int32) if gap_at is None else (k >= gap_at).astype(np.int32)
    field = relabel_target_field(10, 24)
    relabelled = {} if labels is None else {RELABEL_AT_FIELD.name: labels[0], field.name: labels[1]}
    extra = {RELABEL_AT_FIELD.name: RELABEL_AT_FIELD, field.name: field} if labels is not None else None
    with EpisodeWriter(root, name, spec=ERGOCUB, meta={"behaviour": behaviour, **(meta or {})}, extra_fields=extra) as w:
        w.append_many({**relabelled,
            "timestamp_s": k / 30.0, "rgb": rgb,
            "depth_mm": np.broadcast_to((k * 50 % 6000).astype(np.uint16)[:, None, None], (n, 8, 8)).copy(),
            "joint_pos_rad": np.tile(k[:, None] * 1e-3, (1, 21)), "motor_current": np.tile(k[:, None] * 0.01, (1, 8)),
            "walk_goal": np.tile(np.sin(k / 10.0)[:, None], (1, 3)), "segment": seg,
        })  # fmt: skip


@pytest.fixture
def dataset(tmp_path: Path) -> Dataset:
    create_dataset(tmp_path, ERGOCUB, image_size=8)
    _episode(tmp_path, "a", 120, "walk")
    _episode(tmp_path, "b", 200, "walk", gap_at=100)
    _episode(tmp_path, "c", 90, "handwave")
    _episode(tmp_path, "d", 90, "handwave")
    return Dataset(tmp_path)


def test_items_have_documented_shapes_and_values(dataset: Dataset) -> None:
    ids = ["a", "b"]
    stats = compute_stats([dataset.episode(i) for i in ids], ERGOCUB)
    wds = WindowDataset(dataset, ids, stats)
    assert len(wds) == (120 - 75) + 2 * (100 - 75)
    item = wds[7]
    assert item["rgb"].shape == (16, 3, 8, 8) and item["rgb"].dtype == torch.uint8
    assert item["depth"].shape == (16, 1, 8, 8) and item["depth"].dtype == torch.float32
    assert item["state"].shape == (16, 32) and item["target"].shape == (1, 24)
    frames = item["frames"].numpy()
    assert frames.tolist() == list(range(7, 7 + 46, 3))
    np.testing.assert_array_equal(item["rgb"][:, 0, 0, 0].numpy(), frames % 256)  # R channel first
    assert torch.all(item["rgb"][:, 1] == 7)
    np.testing.assert_allclose(item["depth"][:, 0, 0, 0].numpy(), np.minimum(frames * 50 % 6000, 4000) / 4000)
    raw = state_array(dataset.episode("a"))
    np.testing.assert_allclose(item["state"].numpy(), (raw[frames] - stats.mean) / stats.std, rtol=1e-5, atol=1e-6)
    target_frame = frames[-1] + 30
    np.testing.assert_allclose(item["target"][0].numpy(), ((raw[target_frame] - stats.mean) / stats.std)[8:], rtol=1e-5, atol=1e-6)


def test_windows_never_cross_the_gap(dataset: Dataset) -> None:
    stats = compute_stats(dataset.episodes, ERGOCUB)
    wds = WindowDataset(dataset, ["b"], stats)
    for i in range(len(wds)):
        item = wds[i]
        first, tgt = int(item["frames"][0]), int(item["frames"][-1]) + 30
        assert (tgt < 100) or (first >= 100)


def test_a_relabelled_episode_gives_windows_at_its_labelled_frames_with_the_labels_as_targets(tmp_path: Path) -> None:
    create_dataset(tmp_path, ERGOCUB, image_size=8)
    _episode(tmp_path, "demo", 120, "walk")
    at = np.arange(120) % 3 == 1
    labels = np.random.default_rng(0).standard_normal((120, 10, 24)).astype(np.float32)
    _episode(tmp_path, "relabelled", 120, "walk", labels=(at, labels), meta={"relabel": {"stride": 3}})
    ds = Dataset(tmp_path)
    stats = compute_stats(ds.episodes, ERGOCUB)
    wds = WindowDataset(ds, ["demo", "relabelled"], stats, chunk_steps=4)
    newest = {e: wds.index[wds.index[:, 0] == e, 1].tolist() for e in (0, 1)}
    assert newest[0] == list(range(45, 90))
    # A policy drove: windows end at labelled frames, up to the episode's end (no future frame needed).
    assert newest[1] == list(range(46, 120, 3))
    item = wds[len(newest[0]) + 2]
    assert int(item["frames"][-1]) == 52
    target = stats.state_part(labels[52, 6:10], slice(ERGOCUB.n_currents, ERGOCUB.state_dim))
    assert np.array_equal(item["target"].numpy(), target)
    batch = wds.distinct_batch([0, len(newest[0]) + 2])
    assert np.array_equal(batch["target"][1].numpy(), target) and np.array_equal(batch["target"][0], wds[0]["target"])


def test_branch_labels_of_another_geometry_are_refused(tmp_path: Path) -> None:
    create_dataset(tmp_path, ERGOCUB, image_size=8)
    labels = (np.ones(90, bool), np.zeros((90, 10, 24), np.float32))
    _episode(tmp_path, "relabelled", 90, "walk", labels=labels, meta={"relabel": {"stride": 2}})
    ds = Dataset(tmp_path)
    with pytest.raises(DataError, match="branch labels of 10 steps every 2 frames; windows need 10 steps every 3"):
        WindowDataset(ds, ["relabelled"], compute_stats(ds.episodes, ERGOCUB))


def test_lookahead_and_depth_clamp_parameters(dataset: Dataset) -> None:
    cfg = WindowConfig(lookahead_steps=5, depth_clamp_mm=6000.0)  # 0.5 s ahead, 6 m clamp
    stats = compute_stats(dataset.episodes, ERGOCUB)
    wds = WindowDataset(dataset, ["a"], stats, cfg)
    assert len(wds) == 120 - 45 - 15
    item = wds[40]
    frames = item["frames"].numpy()
    np.testing.assert_allclose(item["depth"][:, 0, 0, 0].numpy(), (frames * 50 % 6000) / 6000, atol=1e-6)


def test_stats_from_another_layout_are_refused(dataset: Dataset) -> None:
    stats = compute_stats(dataset.episodes, ERGOCUB)
    bad = type(stats)(names=stats.names[::-1], mean=stats.mean, std=stats.std, n_frames=1, episodes=())
    with pytest.raises(DataError, match="names"):
        WindowDataset(dataset, ["a"], bad)


def test_split_is_by_episode_stratified_and_deterministic(dataset: Dataset) -> None:
    train, val = split_episodes(dataset, val_fraction=0.5, seed=3)
    assert sorted(train + val) == ["a", "b", "c", "d"] and not set(train) & set(val)
    labels = {e.episode_id: e.meta["behaviour"] for e in dataset.episodes}
    assert {labels[e] for e in val} == {"walk", "handwave"} == {labels[e] for e in train}
    assert split_episodes(dataset, val_fraction=0.5, seed=3) == (train, val)
    assert split_episodes(dataset, val_fraction=0.0, seed=3) == (["a", "b", "c", "d"], [])


def test_failed_demonstrations_are_listed_and_split_leaves_them_out(tmp_path: Path) -> None:
    create_dataset(tmp_path, ERGOCUB, image_size=8)
    failed = {"expert": {"success": False, "reason": "dropped_payload"}}
    _episode(tmp_path, "ok", 90, "walk", meta={"expert": {"success": True}})
    _episode(tmp_path, "miss", 90, "walk", meta=failed)
    _episode(tmp_path, "relabelled_miss", 90, "walk", meta={**failed, "relabel": {"stride": 3}})
    _episode(tmp_path, "robot_log", 90, "walk")  # no expert record: a real log is kept
    dataset = Dataset(tmp_path)
    assert failed_demonstrations(dataset) == ["miss"]
    train, val = split_episodes(dataset, val_fraction=0.3, seed=0, exclude=["miss"])
    assert sorted(train + val) == ["ok", "relabelled_miss", "robot_log"]
    with pytest.raises(DataError, match="no episodes left after excluding 4"):
        split_episodes(dataset, val_fraction=0.3, seed=0, exclude=["ok", "miss", "relabelled_miss", "robot_log"])


def test_in_memory_items_equal_streamed_items(dataset: Dataset) -> None:
    ids = ["a", "b", "c"]
    stats = compute_stats([dataset.episode(i) for i in ids], ERGOCUB)
    streamed, held = WindowDataset(dataset, ids, stats), WindowDataset(dataset, ids, stats, in_memory=True)
    assert image_bytes(dataset, ids) == (120 + 200 + 90) * (8 * 8 * 3 + 8 * 8 * 2)
    for i in (0, 30, len(streamed) - 1):
        a, b = streamed[i], held[i]
        assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


@pytest.mark.parametrize("in_memory", [False, True])
def test_distinct_batch_equals_the_collated_windows_reduced_to_distinct_frames(dataset: Dataset, in_memory: bool) -> None:
    from torch.utils.data import default_collate

    from xbg.train.batch import distinct_frames, window_states

    ids = ["a", "b", "c"]
    wds = WindowDataset(dataset, ids, compute_stats([dataset.episode(i) for i in ids], ERGOCUB), in_memory=in_memory)
    # Overlapping neighbours, another segment of b, and another episode with the same frame numbers.
    picks = [3, 4, 5, 50, 51, 0, len(wds) - 1, 60]
    windows = default_collate([wds[i] for i in picks])
    expected, expected_index = distinct_frames(windows)
    got = wds.distinct_batch(picks)
    assert torch.equal(got["frame_index"], expected_index)
    assert set(got) == set(expected) | {"frame_index"}
    for key, value in expected.items():
        assert got[key].dtype == value.dtype and torch.equal(got[key], value), key
    assert torch.equal(window_states(got), windows["state"])
    assert len(got["frames"]) < len(picks) * 16  # shared frames read once


def test_distinct_batches_deal_the_order_in_batches(dataset: Dataset) -> None:
    from xbg.windows.dataset import DistinctBatches

    ids = ["a", "c"]
    wds = WindowDataset(dataset, ids, compute_stats([dataset.episode(i) for i in ids], ERGOCUB))
    order = list(range(len(wds)))[::-1]
    batches = DistinctBatches(wds, order, 16)
    assert len(batches) == -(-len(wds) // 16)
    seen = torch.cat([b["target"] for b in batches])
    assert torch.equal(seen, torch.stack([wds[i]["target"] for i in order]))
    with pytest.raises(IndexError):
        batches[len(batches)]


@pytest.mark.parametrize("chunk", [1, 20])  # one image per chunk: datasets written before 20
def test_read_frames_equals_indexing_for_any_order_repeats_and_gaps(tmp_path: Path, chunk: int) -> None:
    values = np.arange(300 * 4 * 4, dtype=np.uint16).reshape(300, 4, 4)
    array = zarr.create_array(tmp_path / "a.zarr", shape=values.shape, chunks=(chunk, 4, 4), shards=(100, 4, 4),
                              dtype=values.dtype)  # fmt: skip
    array[:] = values
    for frames in ([5, 8, 11], [299, 0, 150, 150, 7], np.arange(0, 300, 3), [42], []):
        np.testing.assert_array_equal(read_frames(array, np.asarray(frames, dtype=np.int64)),
                                      values[np.asarray(frames, dtype=np.int64)])  # fmt: skip
    with pytest.raises(IndexError, match="outside 0..299"):
        read_frames(array, np.array([3, 300]))


def test_relabelled_episodes_always_train_and_leave_the_demonstrations_split_alone(dataset: Dataset, tmp_path: Path) -> None:
    before = split_episodes(dataset, val_fraction=0.5, seed=3)
    labels = (np.ones(90, bool), np.zeros((90, 10, 24), np.float32))
    for i in range(3):
        _episode(tmp_path, f"relabel-r1-walk-{i}", 90, "walk", labels=labels, meta={"relabel": {"stride": 3}})
    train, val = split_episodes(Dataset(tmp_path), val_fraction=0.5, seed=3)
    assert val == before[1] and train == sorted(before[0] + [f"relabel-r1-walk-{i}" for i in range(3)])
