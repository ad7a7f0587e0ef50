"""Import: xbg's own export comes back exact (RGB within the codec), foreign names map through a
mapping file, bad input is refused by name and the good episodes of the same run are kept."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

for _module in ("pyarrow", "av", "pandas"):
    pytest.importorskip(_module)

import av  # noqa: E402
import pyarrow.compute as pc  # noqa: E402
import pyarrow.parquet as pq  # noqa: E402

from xbg.cli.main import main  # noqa: E402
from xbg.dataset import Dataset  # noqa: E402
from xbg.lerobot.layout import load_mapping  # noqa: E402
from xbg.lerobot.load import import_lerobot  # noqa: E402
from xbg.spec import ERGOCUB  # noqa: E402
from xbg.spec.errors import DataError  # noqa: E402

EXACT = ("joint_pos_rad", "motor_current", "walk_goal", "depth_mm", "timestamp_s", "segment", "behaviour_id")


def _copy(exported: Path, tmp_path: Path) -> Path:
    return Path(shutil.copytree(exported, tmp_path / "v3"))


def test_export_then_import_gives_the_episodes_back(tiny_dataset: Path, exported: Path, tmp_path: Path) -> None:
    result = import_lerobot(exported, tmp_path / "back", spec=ERGOCUB, image_size=32)
    assert sorted(result.written) == ["ep-a", "ep-b", "ep-c"] and result.ok
    source, back = Dataset(tiny_dataset), Dataset(tmp_path / "back")
    for a, b in zip(source.episodes, back.episodes, strict=True):
        assert a.episode_id == b.episode_id
        for name in EXACT:
            np.testing.assert_array_equal(a.load(name), b.load(name), err_msg=name)
        rgb_a, rgb_b = a.load("rgb").astype(np.float64), b.load("rgb").astype(np.float64)
        assert 10 * np.log10(255**2 / np.mean((rgb_a - rgb_b) ** 2)) > 30
        assert b.meta["sync_report"] == a.meta["sync_report"] and b.meta["behaviour"] == "sequence"
        assert b.meta["imported_from"]["absent_values"] == []
    again = import_lerobot(exported, tmp_path / "back", spec=ERGOCUB, image_size=32)
    assert sorted(again.kept) == ["ep-a", "ep-b", "ep-c"] and not again.written


def test_a_mapping_file_reads_other_names_and_absent_values(exported: Path, tmp_path: Path) -> None:
    v3 = _copy(exported, tmp_path)
    info = json.loads((v3 / "meta/info.json").read_text())
    info["features"]["observation.state"]["names"] = [f"s{i}" for i in range(32)]
    (v3 / "meta/info.json").write_text(json.dumps(info))
    mapping_file = tmp_path / "mapping.yaml"
    values = {name: f"observation.state[s{i}]" for i, name in enumerate(ERGOCUB.state_names)}
    values.update({name: None for name in ERGOCUB.state_names[:8]})  # no motor currents in this dataset
    mapping_file.write_text(json.dumps({"values": values, "tasks": {"handwave": "walk"}}))
    result = import_lerobot(v3, tmp_path / "out", spec=ERGOCUB, mapping=load_mapping(mapping_file, ERGOCUB), image_size=32)
    assert result.ok
    episode = Dataset(tmp_path / "out").episode("ep-a")
    assert not episode.load("motor_current").any()
    assert episode.meta["imported_from"]["absent_values"] == list(ERGOCUB.state_names[:8])
    assert set(episode.load("behaviour_id").tolist()) == {3, -1}  # handwave mapped onto walk
    state = np.stack(pq.read_table(v3 / "data/chunk-000/file-000.parquet").column("observation.state").to_numpy(zero_copy_only=False))
    np.testing.assert_array_equal(episode.load("joint_pos_rad"), state[:40, 8:29])


def test_a_mapping_file_with_unknown_names_is_refused(tmp_path: Path) -> None:
    bad = tmp_path / "m.json"
    bad.write_text(json.dumps({"values": {"joint_pos/elbow": "observation.state[3]"}}))
    with pytest.raises(DataError, match="'joint_pos/elbow' is not a state value"):
        load_mapping(bad, ERGOCUB)
    bad.write_text(json.dumps({"rgb_camera": "x"}))
    with pytest.raises(DataError, match="unknown keys"):
        load_mapping(bad, ERGOCUB)


@pytest.mark.parametrize(("change", "message"), [
    ("no_info", "missing meta/info.json"),
    ("old_version", "codebase_version 'v2.1'"),
    ("fps", "fps 10"),
    ("no_tasks", "missing meta/tasks.parquet"),
    ("renamed_value", "feature 'observation.state' has no value 'joint_pos.l_elbow'"),
])  # fmt: skip
def test_a_bad_dataset_is_refused_naming_the_file_before_anything_is_written(
    exported: Path, tmp_path: Path, change: str, message: str
) -> None:
    v3 = _copy(exported, tmp_path)
    info_path = v3 / "meta/info.json"
    info = json.loads(info_path.read_text())
    if change == "no_info":
        info_path.unlink()
    elif change == "no_tasks":
        (v3 / "meta/tasks.parquet").unlink()
    else:
        if change == "old_version":
            info["codebase_version"] = "v2.1"
        elif change == "fps":
            info["fps"] = 10
        else:
            names = info["features"]["observation.state"]["names"]
            names[names.index("joint_pos.l_elbow")] = "l_elbow"
        info_path.write_text(json.dumps(info))
    with pytest.raises(DataError, match=message.replace("(", r"\(")) as error:
        import_lerobot(v3, tmp_path / "out", spec=ERGOCUB, image_size=32)
    assert str(v3) in str(error.value)
    assert not (tmp_path / "out").exists()


def test_a_short_episode_or_video_is_rejected_and_the_others_are_written(exported: Path, tmp_path: Path) -> None:
    v3 = _copy(exported, tmp_path)
    data = v3 / "data/chunk-000/file-000.parquet"  # ep-a and ep-b: ep-b loses its last row
    table = pq.read_table(data)
    keep = pc.invert(pc.equal(table.column("index"), 64))
    pq.write_table(table.filter(keep), data)
    video = v3 / "videos/observation.images.head_rgb/chunk-000/file-001.mp4"  # ep-c's: 10 frames of 33
    with av.open(str(video), "w") as container:
        stream = container.add_stream("libx264", rate=30)
        stream.width = stream.height = 32
        stream.pix_fmt = "yuv420p"
        for t in range(10):
            frame = av.VideoFrame.from_ndarray(np.zeros((32, 32, 3), np.uint8), format="rgb24")
            frame.pts = t
            container.mux(stream.encode(frame))
        container.mux(stream.encode(None))
    result = import_lerobot(v3, tmp_path / "out", spec=ERGOCUB, image_size=32)
    assert list(result.written) == ["ep-a"]
    assert "24 rows of episode 1, its episode row says length 25" in result.rejected["ep-b"]
    assert "file-001.mp4" in result.rejected["ep-c"] and "10 frames" in result.rejected["ep-c"]
    assert [e.episode_id for e in Dataset(tmp_path / "out").episodes] == ["ep-a"]
    report = json.loads((tmp_path / "out/ingest_report.json").read_text())
    assert sorted(report["rejected"]) == ["ep-b", "ep-c"]


def test_the_commands_export_and_import(tiny_dataset: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["export", "lerobot", str(tiny_dataset), str(tmp_path / "v3"), "--episodes-per-file", "3"]) == 0
    assert "3 episodes, 98 frames in 1 data and video file(s)" in capsys.readouterr().out
    assert main(["ingest", "--format", "lerobot", str(tmp_path / "v3"), str(tmp_path / "back"), "--image-size", "32"]) == 0
    assert Dataset(tmp_path / "back").spec.name == "ergocub"  # from info.json's robot_type
    assert main(["export", "lerobot", str(tiny_dataset), str(tmp_path / "v3")]) == 2
    assert "already exists" in capsys.readouterr().err
