"""Export: every file LeRobot v3.0 names, checked by an independent reader; the values as xbg stores them."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pytest

for _module in ("pyarrow", "av", "pandas"):  # the lerobot extra, and pandas for the independent reader
    pytest.importorskip(_module)

import pyarrow.parquet as pq  # noqa: E402
from lerobot_data import LENGTHS  # noqa: E402
from PIL import Image  # noqa: E402
from v3_reader import read_v3  # noqa: E402

from xbg.dataset import Dataset  # noqa: E402
from xbg.lerobot.export import ExportConfig, export_lerobot, image_sample, png16  # noqa: E402
from xbg.lerobot.layout import modality  # noqa: E402
from xbg.lerobot.stats import histogram_stats, value_histogram, vector_stats  # noqa: E402
from xbg.spec import ERGOCUB  # noqa: E402
from xbg.spec.errors import DataError  # noqa: E402


def test_the_export_reads_as_v3_and_holds_the_episodes(tiny_dataset: Path, exported: Path) -> None:
    v3 = read_v3(exported)
    info, episodes, data = v3["info"], v3["episodes"], v3["data"]
    assert info["total_episodes"] == 3 and info["total_frames"] == sum(LENGTHS.values()) and info["fps"] == 30
    assert len(list((exported / "data").glob("*/*.parquet"))) == 2  # 2 + 1 episodes
    assert v3["tasks"] == ["handwave", "handshake", "payload_reception", "walk", "unknown"]
    source = Dataset(tiny_dataset)
    for e, ep in enumerate(source.episodes):
        row = episodes.iloc[e]
        rows = data.iloc[row["dataset_from_index"] : row["dataset_to_index"]]
        state = np.stack(rows["observation.state"].to_numpy())
        joints, walk = ep.load("joint_pos_rad"), ep.load("walk_goal")
        np.testing.assert_array_equal(state, np.concatenate([ep.load("motor_current"), joints, walk], axis=1))
        target = np.concatenate([joints, walk], axis=1)
        np.testing.assert_array_equal(np.stack(rows["action"].to_numpy()), np.concatenate([target[1:], target[-1:]]))
        np.testing.assert_array_equal(rows["xbg.timestamp_s"].to_numpy(), ep.load("timestamp_s"))
        depth = np.stack([np.asarray(Image.open(io.BytesIO(v["bytes"]))) for v in rows["observation.images.head_depth"]])
        np.testing.assert_array_equal(depth, ep.load("depth_mm"))
        behaviours = [v3["tasks"][i] for i in rows["task_index"]]
        assert behaviours[0] == ["handwave", "handshake", "payload_reception"][e] and behaviours[-1] == "unknown"
        assert row["xbg/episode_id"] == ep.episode_id and '"dropped": %d' % e in row["xbg/meta"]
        rgb = v3["rgb"]["observation.images.head_rgb"][e].astype(np.float64)
        psnr = 10 * np.log10(255**2 / np.mean((rgb - ep.load("rgb")) ** 2))
        assert psnr > 30, psnr


def test_workers_write_the_same_dataset(tiny_dataset: Path, exported: Path, tmp_path: Path) -> None:
    export_lerobot(tiny_dataset, tmp_path / "two", config=ExportConfig(episodes_per_file=2, workers=2))
    for path in sorted(p.relative_to(exported) for p in exported.rglob("*") if p.is_file()):
        a, b = exported / path, tmp_path / "two" / path
        if path.suffix == ".parquet":
            assert pq.read_table(a).equals(pq.read_table(b)), path
        else:
            assert a.read_bytes() == b.read_bytes(), path


def test_an_existing_output_is_refused_and_a_failed_export_leaves_nothing(
    tiny_dataset: Path, exported: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    with pytest.raises(DataError, match="already exists"):
        export_lerobot(tiny_dataset, exported)
    calls = []

    def disk_full_in_the_second_file(depth: np.ndarray) -> list[bytes]:
        calls.append(1)
        if len(calls) > 2:  # ep-c, the first episode of the second file
            raise OSError(28, "No space left on device")
        return png16(depth)

    monkeypatch.setattr("xbg.lerobot.export.png16", disk_full_in_the_second_file)
    with pytest.raises(OSError, match="No space"):
        export_lerobot(tiny_dataset, tmp_path / "out", config=ExportConfig(episodes_per_file=2))
    assert list(tmp_path.iterdir()) == []  # neither OUT nor its hidden temporary


def test_png16_is_a_lossless_16_bit_png_per_frame() -> None:
    depth = np.random.default_rng(0).integers(0, 65536, (3, 7, 12), dtype=np.uint16)
    depth[0, 0, 0], depth[1, 1, 1] = 0, 65535
    pngs = png16(depth)
    assert len(pngs) == 3
    for png, frame in zip(pngs, depth, strict=True):
        image = Image.open(io.BytesIO(png))
        assert image.mode == "I;16" and image.size == (12, 7)
        np.testing.assert_array_equal(np.asarray(image), frame)


def test_histogram_stats_equal_numpy_on_the_values() -> None:
    images = np.random.default_rng(1).integers(0, 256, (5, 6, 7, 3), dtype=np.uint8)
    stats = histogram_stats(value_histogram(images, 256), n_frames=5, scale=1 / 255)
    x = images.reshape(-1, 3) / 255
    expected = vector_stats(x)
    for name in ("min", "max", "mean", "std", "q01", "q10", "q50", "q90", "q99"):
        np.testing.assert_allclose(np.ravel(stats[name]), expected[name], rtol=1e-12, atol=1e-12, err_msg=name)
    assert np.shape(stats["mean"]) == (3, 1, 1) and stats["count"] == [5]


def test_modality_slices_tile_state_and_action_by_body_part() -> None:
    m = modality(ERGOCUB)
    assert list(m["state"]) == ["arm_currents", "head", "torso", "left_arm", "right_arm", "walking"]
    assert m["action"]["walking"] == {"start": 21, "end": 24, "names": ["walk.forward", "walk.yaw_rate", "walk.lateral"]}
    assert m["state"]["left_arm"]["names"][0] == "joint_pos.l_shoulder_pitch"


def test_image_statistics_count_the_frames_lerobot_samples() -> None:
    assert image_sample(50).tolist() == list(range(50))
    sample = image_sample(485)  # 485 ** 0.75 = 103.1
    assert len(sample) == 103 and sample[0] == 0 and sample[-1] == 484 and np.all(np.diff(sample) > 0)
    assert len(image_sample(100_000)) == 5623
