"""A LeRobotDataset v3.0 reader and checker written from the format's description, not from
xbg's writer: pyarrow, PyAV, Pillow and pandas only, no xbg import.

``read_v3(root)`` checks every file the format names and returns what it decoded; a broken
rule fails with an AssertionError that names the file and the rule.
"""

from __future__ import annotations

import io
import json
from pathlib import Path
from typing import Any

import av
import numpy as np
import pandas as pd
import pyarrow.parquet as pq
from PIL import Image

INFO_KEYS = {"codebase_version", "robot_type", "total_episodes", "total_frames", "total_tasks", "chunks_size",
             "data_files_size_in_mb", "video_files_size_in_mb", "fps", "splits", "data_path", "video_path", "features"}
DEFAULT_COLUMNS = {"timestamp": "float32", "frame_index": "int64", "episode_index": "int64", "index": "int64",
                   "task_index": "int64"}
STATS = {"min", "max", "mean", "std", "count", "q01", "q10", "q50", "q90", "q99"}
QUANTILES = {"q01": 0.01, "q10": 0.10, "q50": 0.50, "q90": 0.90, "q99": 0.99}


def sampled_frames(n: int) -> np.ndarray:
    """The frames of an n-frame episode that LeRobot's image statistics count."""
    count = n if n < 100 else max(100, min(int(n**0.75), 10_000))
    return np.round(np.linspace(0, n - 1, count)).astype(int)


def _stats(x: np.ndarray) -> dict[str, np.ndarray]:
    """Per column of x (N, D): what stats.json must hold (population std)."""
    out = {"min": x.min(0), "max": x.max(0), "mean": x.mean(0), "std": x.std(0)}
    out.update({k: np.quantile(x, q, axis=0) for k, q in QUANTILES.items()})
    return out


def read_v3(root: Path) -> dict[str, Any]:
    root = Path(root)
    info = json.loads((root / "meta/info.json").read_text())
    assert INFO_KEYS <= set(info), f"info.json lacks {INFO_KEYS - set(info)}"
    assert info["codebase_version"] == "v3.0"
    assert isinstance(info["fps"], int) and info["fps"] > 0, "info.json: fps must be a positive int"
    features = info["features"]
    for key, f in features.items():
        assert "/" not in key, f"feature name {key!r} contains '/'"
        assert {"dtype", "shape", "names"} <= set(f), f"feature {key} lacks dtype/shape/names"
    for key, dtype in DEFAULT_COLUMNS.items():
        assert features[key]["dtype"] == dtype and features[key]["shape"] == [1], f"default feature {key}"
    videos = [k for k, f in features.items() if f["dtype"] == "video"]
    images = [k for k, f in features.items() if f["dtype"] == "image"]
    for k in videos:
        assert {"video.codec", "video.pix_fmt", "video.fps", "video.height", "video.width"} <= set(features[k]["info"])

    # tasks: a pandas frame indexed by the task string
    tasks = pd.read_parquet(root / "meta/tasks.parquet")
    assert len(tasks) == info["total_tasks"], "tasks.parquet rows != total_tasks"
    assert list(tasks["task_index"]) == list(range(len(tasks))), "task_index must be the row position"
    task_names = [tasks.iloc[i].name for i in range(len(tasks))]
    assert all(isinstance(t, str) for t in task_names), "tasks.parquet: the task strings must be its index"
    assert all(tasks.loc[t, "task_index"] == i for i, t in enumerate(task_names))

    # episodes: every file under meta/episodes, sorted, concatenated; rows positional
    episode_files = sorted((root / "meta/episodes").glob("*/*.parquet"))
    episodes = pd.concat([pd.read_parquet(f).assign(_file=str(f)) for f in episode_files], ignore_index=True)
    assert len(episodes) == info["total_episodes"]
    assert list(episodes["episode_index"]) == list(range(len(episodes))), "episode rows out of order"
    assert episodes["dataset_from_index"].iloc[0] == 0
    assert (episodes["dataset_from_index"].iloc[1:].to_numpy() == episodes["dataset_to_index"].iloc[:-1].to_numpy()).all()
    assert episodes["dataset_to_index"].iloc[-1] == info["total_frames"]
    assert (episodes["dataset_to_index"] - episodes["dataset_from_index"] == episodes["length"]).all()
    for _, row in episodes.iterrows():
        own = root / f"meta/episodes/chunk-{row['meta/episodes/chunk_index']:03d}/file-{row['meta/episodes/file_index']:03d}.parquet"
        assert str(own) == row["_file"], f"episode {row['episode_index']}: meta/episodes indices name another file"
        assert set(row["tasks"]) <= set(task_names)
    for feature in features:
        if features[feature]["dtype"] != "string":
            assert all(f"stats/{feature}/{s}" in episodes.columns for s in STATS), f"episode stats of {feature}"

    # data: every file under data/, sorted, concatenated; columns = the non-video features
    data_files = sorted((root / "data").glob("*/*.parquet"))
    expected_columns = {k for k, f in features.items() if f["dtype"] != "video"}
    tables = []
    for f in data_files:
        parquet = pq.ParquetFile(f)
        table = parquet.read()
        assert set(table.column_names) == expected_columns, f"{f}: columns {set(table.column_names) ^ expected_columns}"
        in_file = len(set(table.column("episode_index").to_pylist()))
        assert parquet.num_row_groups == in_file, f"{f}: expected one row group per episode"
        tables.append(table)
    data = pd.concat([t.to_pandas() for t in tables], ignore_index=True)
    assert len(data) == info["total_frames"]
    assert (data["index"].to_numpy() == np.arange(len(data))).all(), "index must be the row position"
    fps = info["fps"]
    decoded_rgb: dict[str, list[np.ndarray]] = {k: [] for k in videos}
    for _, row in episodes.iterrows():
        e, n = int(row["episode_index"]), int(row["length"])
        rows = data.iloc[row["dataset_from_index"] : row["dataset_to_index"]]
        assert (rows["episode_index"] == e).all(), f"episode {e}: its index range holds other episodes' rows"
        assert (rows["frame_index"].to_numpy() == np.arange(n)).all()
        assert np.allclose(rows["timestamp"].to_numpy(), np.arange(n) / fps, atol=1e-4), f"episode {e}: timestamps"
        data_file = root / info["data_path"].format(chunk_index=row["data/chunk_index"], file_index=row["data/file_index"])
        assert e in set(pq.read_table(data_file, columns=["episode_index"]).column(0).to_pylist()), \
            f"episode {e} is not in {data_file}"
        for key in videos:
            path = root / info["video_path"].format(video_key=key, chunk_index=row[f"videos/{key}/chunk_index"],
                                                   file_index=row[f"videos/{key}/file_index"])
            start, end = row[f"videos/{key}/from_timestamp"], row[f"videos/{key}/to_timestamp"]
            with av.open(str(path)) as c:
                frames = [(f.time, f.to_ndarray(format="rgb24")) for f in c.decode(c.streams.video[0])]
            clip = [(t, img) for t, img in frames if start - 1e-4 <= t < end - 1e-4]
            assert len(clip) == n, f"{path}: {len(clip)} frames in [{start}, {end}) for episode {e} of {n} rows"
            assert np.allclose([t for t, _ in clip], start + np.arange(n) / fps, atol=1e-4), f"{path}: frame times"
            decoded_rgb[key].append(np.stack([img for _, img in clip]))

    # stats against the data
    stats = json.loads((root / "meta/stats.json").read_text())
    for key, f in features.items():
        if f["dtype"] == "string":
            continue
        assert STATS <= set(stats[key]), f"stats.json: {key} lacks {STATS - set(stats[key])}"
        if key in videos or key in images:  # cameras: the frames LeRobot samples of each episode
            rows = np.concatenate([row["dataset_from_index"] + sampled_frames(int(row["length"])) for _, row in episodes.iterrows()])
            assert stats[key]["count"] == [len(rows)], f"stats.json: {key} count"
        else:
            assert stats[key]["count"] == [info["total_frames"]], f"stats.json: {key} count"
        if key in videos:
            x = np.concatenate(decoded_rgb[key])[rows].reshape(-1, 3).astype(np.float64) / 255
        elif key in images:
            x = np.stack([np.asarray(Image.open(io.BytesIO(data[key].iloc[i]["bytes"]))) for i in rows]).reshape(-1, 1).astype(np.float64)
        else:
            x = np.stack(data[key].to_numpy()).astype(np.float64).reshape(len(data), -1)
        for name, value in _stats(x).items():
            stored = np.asarray(stats[key][name], np.float64).reshape(-1)
            # a video is lossy and its stats come from the frames before encoding: the extremes
            # move with every sharp edge, the mean, spread and inner quantiles by a few levels
            if key in videos and name in ("min", "max", "q01", "q99"):
                continue
            tol = 0.03 if key in videos else 1e-6
            assert np.allclose(stored, value, atol=tol, rtol=1e-6), f"stats.json: {key}/{name} {stored} vs {value}"

    # modality.json (GR00T): slices within the vectors, names as in info.json
    modality_path = root / "meta/modality.json"
    modality = json.loads(modality_path.read_text()) if modality_path.exists() else {}
    for group, feature in (("state", "observation.state"), ("action", "action")):
        covered = []
        for name, part in modality.get(group, {}).items():
            assert 0 <= part["start"] < part["end"] <= features[feature]["shape"][0], f"modality {group}.{name}"
            assert part["names"] == features[feature]["names"][part["start"] : part["end"]], f"modality {group}.{name} names"
            covered += range(part["start"], part["end"])
        if group in modality:
            assert sorted(covered) == list(range(features[feature]["shape"][0])), f"modality {group} does not tile"
    return {"info": info, "tasks": task_names, "episodes": episodes, "data": data, "rgb": decoded_rgb,
            "stats": stats, "modality": modality}
