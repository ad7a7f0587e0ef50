"""``xbg export lerobot DATASET OUT``: an episode dataset as a LeRobotDataset v3.0 directory.

Episodes are written in blocks of ``ExportConfig.episodes_per_file`` (in id order): a block is
one data file and one video file, so blocks are independent and ``workers`` processes write
them side by side; the output is the same for any number of workers. Everything is written
into a hidden directory beside ``OUT`` that is renamed to ``OUT`` when complete.

What is not exported: simulator state (``sim_qpos``, ``sim_qvel``), privileged labels and the
branch labels of relabelled episodes (their ``action`` is the next frame, as for any episode).
"""

from __future__ import annotations

import json
import os
import shutil
import struct
import zlib
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor
from dataclasses import dataclass
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import numpy as np

from xbg.dataset.atomic import fsync_tree, write_json_atomic
from xbg.dataset.reader import Dataset, Episode
from xbg.lerobot import layout as L
from xbg.lerobot.stats import histogram_stats, value_histogram, vector_stats
from xbg.spec.behaviours import behaviour_name
from xbg.spec.errors import DataError
from xbg.spec.robot import RobotSpec

WRITER_META_KEYS = ("schema_version", "episode_id", "robot", "n_frames", "duration_s", "extra_fields")
"""``meta.json`` keys the episode writer sets itself: not carried in ``xbg/meta``."""


@dataclass(frozen=True, kw_only=True)
class ExportConfig:
    """``episodes_per_file``: episodes per data and video file (20 episodes of 15 s at 96 px
    are ~45 MB of data, most of it depth PNG; ~5x that at 224 px). ``crf``: x264 quality,
    0 = lossless luma, 18 = visually lossless. ``workers``: processes writing blocks."""

    episodes_per_file: int = 20
    crf: int = 18
    workers: int = 1

    def __post_init__(self) -> None:
        if self.episodes_per_file < 1 or self.workers < 1 or not 0 <= self.crf <= 51:
            raise ValueError(f"invalid export settings {self}")


def png16(depth_mm: np.ndarray) -> list[bytes]:
    """uint16 (T, H, W) -> one 16-bit greyscale PNG per frame: every row "Up"-filtered (over
    the whole episode at once), deflate level 1.

    Written by hand because Pillow's 16-bit encoder (no filter choice) took 0.85 ms per 96 px
    frame and made files 1.8x larger; this takes about 0.2 ms (AMD EPYC). Any PNG decoder reads
    it (tests: Pillow)."""
    t, h, w = depth_mm.shape
    rows = np.ascontiguousarray(depth_mm, dtype=">u2").view(np.uint8).reshape(t, h, 2 * w)
    raw = np.empty((t, h, 2 * w + 1), np.uint8)
    raw[:, :, 0] = 2  # Up: each byte minus the byte above (the first row's "above" is zeros)
    raw[:, 0, 1:] = rows[:, 0]
    np.subtract(rows[:, 1:], rows[:, :-1], out=raw[:, 1:, 1:])

    def chunk(kind: bytes, body: bytes) -> bytes:
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))

    head = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 16, 0, 0, 0, 0))  # 16-bit grey
    tail = chunk(b"IEND", b"")
    return [head + chunk(b"IDAT", zlib.compress(frame, 1)) + tail for frame in raw]


def image_sample(n_frames: int) -> np.ndarray:
    """Frame indices of an episode that its image statistics count, as LeRobot samples them:
    all of up to 100 frames, else ``max(100, min(n ** 0.75, 10000))`` evenly spaced ones."""
    count = n_frames if n_frames < 100 else max(100, min(int(n_frames**0.75), 10_000))
    return np.unique(np.round(np.linspace(0, n_frames - 1, count)).astype(np.int64))


def frame_features(spec: RobotSpec, image_size: int, fps: int) -> dict[str, dict[str, Any]]:
    """``info.json``'s ``features`` of an xbg export."""
    s = image_size
    scalar = {"shape": [1], "names": None}
    return {
        L.STATE: {"dtype": "float32", "shape": [spec.state_dim], "names": L.state_value_names(spec)},
        L.ACTION: {"dtype": "float32", "shape": [spec.target_dim], "names": L.action_value_names(spec)},
        L.RGB: {"dtype": "video", "shape": [s, s, 3], "names": ["height", "width", "channels"],
                "info": {"video.height": s, "video.width": s, "video.codec": "h264", "video.pix_fmt": "yuv420p",
                         "video.is_depth_map": False, "video.fps": fps, "video.channels": 3, "has_audio": False}},
        L.DEPTH: {"dtype": "image", "shape": [s, s, 1], "names": ["height", "width", "channels"],
                  "info": {"is_depth_map": True, "unit": "mm", "encoding": "png, 16-bit greyscale", "no_data": 0}},
        L.TIMESTAMP_S: {"dtype": "float64", **scalar},
        L.SEGMENT: {"dtype": "int64", **scalar},  # as LeRobot's own index columns
        "timestamp": {"dtype": "float32", **scalar},
        **{name: {"dtype": "int64", **scalar} for name in L.DEFAULT_FEATURES[1:]},
    }  # fmt: skip


@dataclass(frozen=True, kw_only=True)
class _Block:
    """One data file and one video file: ``episode_ids`` from global episode ``first_episode``
    and global frame ``first_index`` on."""

    dataset: str
    out: str
    episode_ids: tuple[str, ...]
    first_episode: int
    first_index: int
    file_number: int
    task_index: dict[int, int]  # behaviour id -> task index
    tasks: tuple[str, ...]
    crf: int


def _load(dataset: Dataset, episode_id: str) -> tuple[Episode, np.ndarray, np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """An episode's images (T, H, W, 3), (T, H, W), behaviour ids (T,) and its numeric columns."""
    ep = dataset.episode(episode_id)
    joints, walk = ep.load("joint_pos_rad"), ep.load("walk_goal")
    target = np.concatenate([joints, walk], axis=1)
    columns = {
        L.STATE: np.concatenate([ep.load("motor_current"), joints, walk], axis=1).astype(np.float32),
        L.ACTION: np.concatenate([target[1:], target[-1:]]).astype(np.float32),
        L.TIMESTAMP_S: ep.load("timestamp_s").astype(np.float64),
        L.SEGMENT: ep.load("segment").astype(np.int64),
    }
    return ep, ep.load("rgb"), ep.load("depth_mm"), ep.load("behaviour_id").astype(np.int64), columns


def _write_block(block: _Block) -> dict[str, Any]:
    """Write one block; returns per episode its row of ``meta/episodes`` and its numeric columns
    (``episodes``), and for the global stats the block's image histograms summed (``hist``)
    over its ``sampled`` frames."""
    import av
    import pyarrow as pa
    import pyarrow.parquet as pq

    dataset = Dataset(Path(block.dataset))
    spec, size, fps = dataset.spec, dataset.image_size, int(round(dataset.header["camera_hz"]))
    chunk, file = L.chunk_file(block.file_number)
    data_path = Path(block.out) / L.DATA_PATH.format(chunk_index=chunk, file_index=file)
    video_path = Path(block.out) / L.VIDEO_PATH.format(video_key=L.RGB, chunk_index=chunk, file_index=file)
    data_path.parent.mkdir(parents=True, exist_ok=True)
    video_path.parent.mkdir(parents=True, exist_ok=True)
    container = av.open(str(video_path), "w")
    stream = container.add_stream("libx264", rate=fps)
    stream.width = stream.height = size
    stream.pix_fmt = "yuv420p"
    stream.codec_context.gop_size = 2  # LeRobot's setting: any frame is at most one frame from a key frame
    stream.codec_context.thread_count = 1  # x264's threads cost 3x at 96 px (one run); blocks run in parallel
    stream.options = {"crf": str(block.crf), "bf": "0", "preset": "ultrafast"}
    writer: pq.ParquetWriter | None = None
    # depth PNGs deflate on a thread while x264 encodes the RGB frames: 25.7 against 30.0 s for the
    # demo's 112 episodes (one process, AMD EPYC); reading the next episode there too gained nothing
    png_thread = ThreadPoolExecutor(1)
    results, video_frames, index = [], 0, block.first_index
    block_hist = {L.RGB: np.zeros((3, 256), np.int64), L.DEPTH: np.zeros((1, 65536), np.int64)}
    block_sampled = 0
    try:
        for k, episode_id in enumerate(block.episode_ids):
            ep, rgb, depth, behaviour, columns = _load(dataset, episode_id)
            n = ep.n_frames
            depth_png = png_thread.submit(png16, depth)
            columns.update({
                "timestamp": (np.arange(n) / fps).astype(np.float32),
                "frame_index": np.arange(n, dtype=np.int64),
                "episode_index": np.full(n, block.first_episode + k, np.int64),
                "index": np.arange(index, index + n, dtype=np.int64),
                "task_index": np.array([block.task_index[int(b)] for b in behaviour], np.int64),
            })  # fmt: skip
            for t, frame in enumerate(rgb):
                picture = av.VideoFrame.from_ndarray(frame, format="rgb24")
                picture.pts = video_frames + t
                container.mux(stream.encode(picture))
            table = pa.table({
                L.STATE: pa.FixedSizeListArray.from_arrays(pa.array(columns[L.STATE].ravel()), spec.state_dim),
                L.ACTION: pa.FixedSizeListArray.from_arrays(pa.array(columns[L.ACTION].ravel()), spec.target_dim),
                L.DEPTH: pa.StructArray.from_arrays([pa.array(depth_png.result(), pa.binary()),
                                                     pa.nulls(n, pa.string())], names=["bytes", "path"]),
                **{name: pa.array(columns[name]) for name in (L.TIMESTAMP_S, L.SEGMENT, *L.DEFAULT_FEATURES)},
            })  # fmt: skip
            if writer is None:
                writer = pq.ParquetWriter(data_path, table.schema, compression="snappy")
            writer.write_table(table, row_group_size=n)
            sampled = image_sample(n)
            hist = {L.RGB: value_histogram(rgb[sampled], 256), L.DEPTH: value_histogram(depth[sampled], 65536)}
            stats = {name: vector_stats(values) for name, values in columns.items()}
            stats[L.RGB] = histogram_stats(hist[L.RGB], n_frames=len(sampled), scale=1 / 255)
            stats[L.DEPTH] = histogram_stats(hist[L.DEPTH], n_frames=len(sampled), scale=1.0)
            for key, counts in hist.items():
                block_hist[key] += counts
            block_sampled += len(sampled)
            meta = {key: value for key, value in ep.meta.items() if key not in WRITER_META_KEYS}
            seen = list(dict.fromkeys(columns["task_index"].tolist()))
            row = {
                "episode_index": block.first_episode + k,
                "tasks": [block.tasks[i] for i in seen],
                "length": n,
                "data/chunk_index": chunk, "data/file_index": file,
                "dataset_from_index": index, "dataset_to_index": index + n,
                f"videos/{L.RGB}/chunk_index": chunk, f"videos/{L.RGB}/file_index": file,
                f"videos/{L.RGB}/from_timestamp": video_frames / fps,
                f"videos/{L.RGB}/to_timestamp": (video_frames + n) / fps,
                "meta/episodes/chunk_index": 0, "meta/episodes/file_index": 0,
                **{f"stats/{feature}/{name}": value for feature, s in stats.items() for name, value in s.items()},
                L.EPISODE_ID_COLUMN: episode_id,
                L.META_COLUMN: json.dumps(meta),
            }  # fmt: skip
            results.append({"row": row, "columns": columns})
            video_frames += n
            index += n
        container.mux(stream.encode(None))
    finally:
        png_thread.shutdown(cancel_futures=True)
        container.close()
        if writer is not None:
            writer.close()
    return {"episodes": results, "hist": block_hist, "sampled": block_sampled}


def export_lerobot(dataset_root: Path, out: Path, *, config: ExportConfig | None = None) -> dict[str, Any]:
    """Write the episodes of ``dataset_root`` as a LeRobot v3.0 dataset at ``out`` (which must
    not exist). Returns a summary: episodes, frames, files, tasks."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    config = config or ExportConfig()
    dataset_root, out = Path(dataset_root), Path(out)
    dataset = Dataset(dataset_root)
    if out.exists():
        raise DataError("already exists; export into a new directory", source=str(out))
    episodes = dataset.episodes
    if not episodes:
        raise DataError("the dataset has no episodes", source=str(dataset_root))
    spec, size, fps = dataset.spec, dataset.image_size, int(round(dataset.header["camera_hz"]))
    behaviour_ids = sorted({int(b) for ep in episodes for b in np.unique(ep.load("behaviour_id"))},
                           key=lambda b: (b < 0, b))  # fmt: skip
    tasks = tuple(behaviour_name(b) for b in behaviour_ids)
    task_index = {b: i for i, b in enumerate(behaviour_ids)}
    tmp = out.parent / f".{out.name}.tmp-{os.getpid()}"
    shutil.rmtree(tmp, ignore_errors=True)
    blocks, first_index = [], 0
    for number, start in enumerate(range(0, len(episodes), config.episodes_per_file)):
        part = episodes[start : start + config.episodes_per_file]
        blocks.append(_Block(dataset=str(dataset_root), out=str(tmp), episode_ids=tuple(e.episode_id for e in part),
                             first_episode=start, first_index=first_index, file_number=number,
                             task_index=task_index, tasks=tasks, crf=config.crf))  # fmt: skip
        first_index += sum(e.n_frames for e in part)
    try:
        if config.workers > 1 and len(blocks) > 1:
            with ProcessPoolExecutor(min(config.workers, len(blocks)), mp_context=get_context("spawn")) as pool:
                parts = list(pool.map(_write_block, blocks))
        else:
            parts = [_write_block(block) for block in blocks]
        written = [episode for part in parts for episode in part["episodes"]]
        columns = {name: np.concatenate([w["columns"][name] for w in written]) for name in written[0]["columns"]}
        stats = {name: vector_stats(values) for name, values in columns.items()}
        n_frames, n_sampled = len(columns["index"]), sum(part["sampled"] for part in parts)
        for key, scale in ((L.RGB, 1 / 255), (L.DEPTH, 1.0)):
            stats[key] = histogram_stats(sum(part["hist"][key] for part in parts), n_frames=n_sampled, scale=scale)
        episodes_path = tmp / L.EPISODES_PATH.format(chunk_index=0, file_index=0)
        episodes_path.parent.mkdir(parents=True)
        pq.write_table(pa.Table.from_pylist([w["row"] for w in written]), episodes_path, compression="snappy")
        _write_tasks(tmp / L.TASKS_PATH, tasks)
        write_json_atomic(tmp / L.STATS_PATH, stats)
        write_json_atomic(tmp / L.MODALITY_PATH, L.modality(spec))
        write_json_atomic(tmp / L.INFO_PATH, {
            "codebase_version": L.CODEBASE_VERSION, "robot_type": spec.name,
            "total_episodes": len(episodes), "total_frames": n_frames, "total_tasks": len(tasks),
            "chunks_size": L.CHUNKS_SIZE, "data_files_size_in_mb": 100, "video_files_size_in_mb": 200,
            "fps": fps, "splits": {"train": f"0:{len(episodes)}"},
            "data_path": L.DATA_PATH, "video_path": L.VIDEO_PATH,
            "features": frame_features(spec, size, fps),
        })  # fmt: skip
        fsync_tree(tmp)
        os.rename(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return {"out": str(out), "episodes": len(episodes), "frames": n_frames, "files": len(blocks), "tasks": list(tasks)}


def _write_tasks(path: Path, tasks: tuple[str, ...]) -> None:
    """``meta/tasks.parquet`` as ``DataFrame({"task_index": ...}, index=tasks).to_parquet`` writes
    it, without pandas: the task strings are the index column ``task``, declared in the schema's
    ``pandas`` metadata, which LeRobot's reader needs for ``tasks.loc[task]``."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    pandas_meta = {
        "index_columns": ["task"],
        "column_indexes": [{"name": None, "field_name": None, "pandas_type": "unicode", "numpy_type": "object",
                            "metadata": {"encoding": "UTF-8"}}],
        "columns": [{"name": "task_index", "field_name": "task_index", "pandas_type": "int64", "numpy_type": "int64", "metadata": None},
                    {"name": "task", "field_name": "task", "pandas_type": "unicode", "numpy_type": "object", "metadata": None}],
        "creator": {"library": "pyarrow", "version": pa.__version__},
        "pandas_version": "2.2.3",
    }  # fmt: skip
    table = pa.table({"task_index": pa.array(range(len(tasks)), pa.int64()), "task": pa.array(tasks, pa.string())})
    path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(table.replace_schema_metadata({b"pandas": json.dumps(pandas_meta).encode()}), path)
