"""``xbg ingest --format lerobot SRC OUT``: a LeRobotDataset v3.0 directory -> xbg episodes.

Reads the format from its files (``layout``), not through lerobot: ``meta/info.json``,
``meta/tasks.parquet``, ``meta/episodes/*/*.parquet``, the data files and the RGB videos. A
``Mapping`` says where each of xbg's 32 state values, the cameras and the clock are; the
default is xbg's own export, so ``export`` then ``import`` gives the same joints, currents and
walking goals bit for bit, depth exactly and RGB within the codec's error.

As ``xbg ingest`` does for robot logs, a bad episode is rejected by name and the others are
still written; an episode an earlier import wrote from the same source is kept. What is
refused for the whole dataset: a missing or unreadable meta file, another codebase version,
a frame rate other than xbg's camera rate, and mapped names the dataset does not have.
"""

from __future__ import annotations

import io
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from xbg.dataset.atomic import write_json_atomic
from xbg.dataset.image import resize_crop_depth, resize_crop_rgb
from xbg.dataset.reader import Episode
from xbg.dataset.schema import EPISODES_DIR
from xbg.dataset.writer import EpisodeWriter, create_dataset
from xbg.ingest.ingest import IngestResult, nothing_written
from xbg.lerobot import layout as L
from xbg.lerobot.export import WRITER_META_KEYS
from xbg.spec.behaviours import BEHAVIOURS, behaviour_id
from xbg.spec.errors import DataError
from xbg.spec.robot import RobotSpec
from xbg.spec.timing import TIMING


class LeRobotSource:
    """A v3.0 dataset directory, read: info, tasks, episode rows; data and video per episode."""

    def __init__(self, root: Path) -> None:
        import pyarrow.parquet as pq

        self.root = Path(root)
        self.info: dict[str, Any] = L.read_json(self.root, L.INFO_PATH)
        version = self.info.get("codebase_version")
        if version != L.CODEBASE_VERSION:
            raise DataError(f"codebase_version {version!r}, this reader reads {L.CODEBASE_VERSION!r}",
                            source=str(self.root / L.INFO_PATH))  # fmt: skip
        self.features: dict[str, dict[str, Any]] = self.info.get("features") or {}
        self.fps = float(self.info.get("fps", 0))
        self.tasks = self._read_tasks()
        files = sorted((self.root / "meta/episodes").glob("*/*.parquet"))
        if not files:
            raise DataError("no meta/episodes/*/*.parquet: not a LeRobot v3 dataset", source=str(self.root))
        self.episodes: list[dict[str, Any]] = [row for f in files for row in _read(pq.read_table, f).to_pylist()]

    def _read_tasks(self) -> list[str]:
        """Task strings by task index: the pandas index of ``meta/tasks.parquet`` (or a ``task``
        column), ordered by ``task_index``."""
        import pyarrow.parquet as pq

        path = self.root / L.TASKS_PATH
        if not path.exists():
            raise DataError(f"missing {L.TASKS_PATH}", source=str(path))
        table = _read(pq.read_table, path)
        metadata = table.schema.metadata or {}
        index_columns = json.loads(metadata.get(b"pandas", b"{}")).get("index_columns", [])
        names = [c for c in (*index_columns, "task", "__index_level_0__") if isinstance(c, str) and c in table.column_names]
        if not names or "task_index" not in table.column_names:
            raise DataError("expected a task_index column and the task strings as its index", source=str(path))
        by_index = dict(zip(table.column("task_index").to_pylist(), table.column(names[0]).to_pylist(), strict=True))
        if sorted(by_index) != list(range(len(by_index))):
            raise DataError(f"task_index is not 0..{len(by_index) - 1}", source=str(path))
        return [by_index[i] for i in range(len(by_index))]

    def state_plan(self, spec: RobotSpec, mapping: L.Mapping) -> list[tuple[str, int] | None]:
        """Per ``spec.state_names`` entry, the (feature, position) it is read from, or None where
        the mapping leaves it absent; a DataError for a name the dataset does not have."""
        plan: list[tuple[str, int] | None] = []
        for name in spec.state_names:
            ref = mapping.value_ref(name)
            plan.append(None if ref is None else (ref[0], self.value_index(*ref)))
        return plan

    def value_index(self, feature: str, value: str) -> int:
        """Position of ``value`` (a name in ``info.json``, or an index) in ``feature``."""
        spec = self.features.get(feature)
        if spec is None:
            raise DataError(f"no feature {feature!r}; features: {', '.join(self.features)}", source=str(self.root / L.INFO_PATH))
        width = int(np.prod(spec.get("shape") or [1]))
        names = spec.get("names")
        if isinstance(names, dict) and len(names) == 1:  # older writers: {"motors": [...]}
            names = next(iter(names.values()))
        if isinstance(names, list) and value in names:
            return names.index(value)
        if value.isdigit() and int(value) < width:
            return int(value)
        raise DataError(f"feature {feature!r} has no value {value!r}" + (f"; names: {', '.join(map(str, names))}" if isinstance(names, list) else ""),
                        source=str(self.root / L.INFO_PATH))  # fmt: skip

    def file(self, template_key: str, row: dict[str, Any], prefix: str, **extra: str) -> Path:
        template = self.info.get(template_key)
        if not template:
            raise DataError(f"info.json has no {template_key}", source=str(self.root / L.INFO_PATH))
        return self.root / template.format(chunk_index=row[f"{prefix}/chunk_index"], file_index=row[f"{prefix}/file_index"], **extra)

    def rows(self, row: dict[str, Any]) -> tuple[Any, Path]:
        """The episode's rows of its data file (a pyarrow Table), checked against its episode
        row, and the file."""
        import pyarrow.parquet as pq

        path = self.file("data_path", row, "data")
        index = int(row["episode_index"])
        table = _read(lambda p: pq.read_table(p, filters=[("episode_index", "=", index)]), path)
        if table.num_rows != int(row["length"]):
            raise DataError(f"{table.num_rows} rows of episode {index}, its episode row says length {row['length']}", source=str(path))
        if "frame_index" in table.column_names:
            order = np.asarray(table.column("frame_index"))
            if not np.array_equal(order, np.arange(len(order))):
                raise DataError(f"episode {index}'s frame_index is not 0..{len(order) - 1} in order", source=str(path))
        return table, path

    def video(self, key: str, row: dict[str, Any]) -> tuple[np.ndarray, Path]:
        """Frames (T, H, W, 3) uint8 of ``key`` whose times lie in the episode's
        ``[from_timestamp, to_timestamp)`` (half a frame of tolerance), and the file."""
        import av

        path = self.file("video_path", row, f"videos/{key}", video_key=key)
        start, end = float(row[f"videos/{key}/from_timestamp"]), float(row[f"videos/{key}/to_timestamp"])
        half = 0.5 / self.fps
        frames = []
        try:
            with av.open(str(path)) as container:
                stream = container.streams.video[0]
                container.seek(int(max(start - half, 0) / stream.time_base), stream=stream, backward=True)
                for frame in container.decode(stream):
                    if frame.time is None or frame.time < start - half:
                        continue
                    if frame.time >= end - half:
                        break
                    frames.append(frame.to_ndarray(format="rgb24"))
        except (av.error.FFmpegError, IndexError) as exc:
            raise DataError(f"unreadable video ({exc})", source=str(path)) from None
        if len(frames) != int(row["length"]):
            raise DataError(f"{len(frames)} frames in [{start:.4f}, {end:.4f}) s for episode {row['episode_index']}, "
                            f"which has {row['length']} rows", source=str(path))  # fmt: skip
        return np.stack(frames), path


def _read(reader: Callable[[Path], Any], path: Path) -> Any:
    import pyarrow as pa

    try:
        return reader(path)
    except FileNotFoundError:
        raise DataError("missing", source=str(path)) from None
    except (OSError, pa.ArrowException) as exc:
        raise DataError(f"unreadable parquet ({exc})", source=str(path)) from None


def _column(table: Any, name: str, source: Path) -> np.ndarray:
    """A data column as (T,) or (T, D) numpy."""
    if name not in table.column_names:
        raise DataError(f"no column {name!r}", source=str(source))
    import pyarrow as pa

    column = table.column(name).combine_chunks()
    if pa.types.is_fixed_size_list(column.type) or pa.types.is_list(column.type):
        values = np.asarray(column.flatten())
        if len(values) % max(len(column), 1):
            raise DataError(f"column {name!r} has rows of different lengths", source=str(source))
        return values.reshape(len(column), -1)
    return np.asarray(column)


def _depth_mm(table: Any, mapping: L.Mapping, source: Path) -> np.ndarray:
    """(T, H, W) uint16 mm from the PNG image feature ``mapping.depth``."""
    from PIL import Image

    if mapping.depth not in table.column_names:
        raise DataError(f"no depth column {mapping.depth!r} (depth must be an image feature)", source=str(source))
    images = table.column(mapping.depth).combine_chunks().field("bytes").to_pylist()
    out = []
    for frame, data in enumerate(images):
        try:
            depth = np.asarray(Image.open(io.BytesIO(data)))
        except (OSError, TypeError, ValueError) as exc:
            raise DataError(f"undecodable depth image ({exc})", source=str(source), frame=frame, field=mapping.depth) from None
        if depth.ndim != 2:
            raise DataError(f"depth image of shape {depth.shape}, expected one channel", source=str(source), frame=frame, field=mapping.depth)
        out.append(np.clip(np.rint(depth.astype(np.float64) * mapping.depth_scale_mm), 0, 65535).astype(np.uint16))
    return np.stack(out)


def _behaviours(task_index: np.ndarray, tasks: list[str], mapping: L.Mapping) -> np.ndarray:
    """Per-frame behaviour id: the task's name through ``mapping.tasks``, -1 if no behaviour."""
    ids = []
    for task in tasks:
        name = mapping.tasks.get(task, task)
        ids.append(behaviour_id(name) if name in BEHAVIOURS else -1)
    return np.asarray(ids, np.int16)[task_index]


def _episode_arrays(source: LeRobotSource, row: dict[str, Any], spec: RobotSpec, mapping: L.Mapping,
                    plan: list[tuple[str, int] | None], image_size: int
                    ) -> tuple[dict[str, np.ndarray], list[str], dict[str, str]]:  # fmt: skip
    """The episode's xbg fields (the state read as ``plan`` says), the state values the mapping
    leaves absent, and its files."""
    table, data_path = source.rows(row)
    n = table.num_rows
    features = {ref[0]: _column(table, ref[0], data_path).reshape(n, -1) for ref in plan if ref is not None}
    state = np.zeros((n, spec.state_dim), np.float32)
    for i, ref in enumerate(plan):
        if ref is not None:
            state[:, i] = features[ref[0]][:, ref[1]]
    absent = [name for name, ref in zip(spec.state_names, plan, strict=True) if ref is None]
    nc, nj = spec.n_currents, spec.n_joints
    rgb, video_path = source.video(mapping.rgb, row)
    clock = mapping.timestamp_s if mapping.timestamp_s in table.column_names else "timestamp"
    arrays = {
        "motor_current": state[:, :nc], "joint_pos_rad": state[:, nc : nc + nj], "walk_goal": state[:, nc + nj :],
        "rgb": np.stack([resize_crop_rgb(f, image_size) for f in rgb]),
        "depth_mm": np.stack([resize_crop_depth(d, image_size) for d in _depth_mm(table, mapping, data_path)]),
        "timestamp_s": _column(table, clock, data_path).astype(np.float64).reshape(n),
        "segment": (_column(table, mapping.segment, data_path).reshape(n).astype(np.int32)
                    if mapping.segment in table.column_names else np.zeros(n, np.int32)),
        "behaviour_id": _behaviours(_column(table, "task_index", data_path).reshape(n).astype(np.int64), source.tasks, mapping),
    }  # fmt: skip
    return arrays, absent, {"data_file": str(data_path), "video_file": str(video_path)}


def import_lerobot(
    src: Path,
    out_root: Path,
    *,
    spec: RobotSpec,
    mapping: L.Mapping | None = None,
    image_size: int = TIMING.image_size,
    on_episode: Callable[[str, str], None] | None = None,
) -> IngestResult:
    """Import every episode of the LeRobot v3.0 dataset ``src`` into the xbg dataset
    ``out_root`` (created or appended to); ``ingest_report.json`` lists written, kept and
    rejected episodes. Episode ids are the export's (``xbg/episode_id``) or ``lerobot-NNNNNN``."""
    source = LeRobotSource(src)
    mapping = mapping or L.default_mapping(spec)
    if abs(source.fps - TIMING.camera_hz) > 1e-6:
        raise DataError(f"fps {source.fps:g}, but xbg's windows are {TIMING.camera_hz:g} Hz camera frames: resample first",
                        source=str(source.root / L.INFO_PATH))  # fmt: skip
    plan = source.state_plan(spec, mapping)  # every mapped name exists, before anything is written
    for key in (mapping.rgb, mapping.depth):
        if key not in source.features:
            raise DataError(f"no camera feature {key!r}; features: {', '.join(source.features)}", source=str(source.root / L.INFO_PATH))
    if source.features[mapping.depth].get("dtype") != "image":
        raise DataError(f"depth feature {mapping.depth!r} is a {source.features[mapping.depth].get('dtype')}; "
                        "xbg reads depth from 16-bit PNG image features", source=str(source.root / L.INFO_PATH))  # fmt: skip
    create_dataset(out_root, spec, image_size=image_size)
    result = IngestResult()
    origin = {"format": f"lerobot {L.CODEBASE_VERSION}", "root": str(source.root.resolve())}
    for row in source.episodes:
        index = int(row["episode_index"])
        episode_id = str(row.get(L.EPISODE_ID_COLUMN) or f"lerobot-{index:06d}")
        imported_from = {**origin, "episode_index": index}
        existing = Path(out_root) / EPISODES_DIR / episode_id
        try:
            if existing.exists():
                earlier = Episode(existing).meta.get("imported_from") or {}
                if {k: earlier.get(k) for k in imported_from} != imported_from:
                    raise DataError(f"an episode {episode_id} is already there, not imported from episode {index} of "
                                    f"{source.root}: import into another directory or delete it", source=str(existing))  # fmt: skip
                result.kept[episode_id] = imported_from
                status = "kept (already imported from this dataset)"
            else:
                arrays, absent, files = _episode_arrays(source, row, spec, mapping, plan, image_size)
                meta = json.loads(row[L.META_COLUMN]) if row.get(L.META_COLUMN) else {"source": "lerobot"}
                meta = {k: v for k, v in meta.items() if k not in WRITER_META_KEYS}
                names = sorted({BEHAVIOURS[b] for b in arrays["behaviour_id"] if b >= 0})
                meta.setdefault("behaviour", names[0] if len(names) == 1 else "unknown")
                report = {**imported_from, **files, "absent_values": absent, "tasks": row.get("tasks")}
                with EpisodeWriter(out_root, episode_id, spec=spec, meta={**meta, "imported_from": report}) as writer:
                    writer.append_many(arrays)
                result.written[episode_id] = report
                status = "ok"
        except DataError as exc:
            result.rejected[episode_id] = str(exc)
            status = f"REJECTED: {exc}"
        except OSError as exc:  # a full disk: this episode is lost, not the run
            result.rejected[episode_id] = nothing_written(exc)
            status = f"REJECTED: {result.rejected[episode_id]}"
        if on_episode:
            on_episode(episode_id, status)
    write_json_atomic(Path(out_root) / "ingest_report.json",
                      {"source": origin, "written": result.written, "kept": result.kept, "rejected": result.rejected})  # fmt: skip
    return result
