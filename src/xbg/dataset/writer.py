"""Atomic episode writer: frames stream into a hidden temp dir that is renamed when complete.

A killed writer leaves only ``episodes/.tmp-*``, which readers never list and the next
writer in the same dataset removes. Frames are buffered and flushed one whole shard at a
time, so memory stays bounded for arbitrarily long episodes.
"""

from __future__ import annotations

import json
import os
import shutil
import uuid
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
import zarr
from zarr.codecs import BloscCodec

from xbg import __version__
from xbg.dataset.atomic import fsync_dir, fsync_tree, pid_alive, sha256_file, write_json_atomic
from xbg.dataset.schema import (
    EPISODES_DIR,
    IMAGE_CHUNK_FRAMES,
    INTEGRITY_FILE,
    INTEGRITY_FORMAT,
    SCHEMA_VERSION,
    SHARD_FRAMES,
    TMP_PREFIX,
    FrameField,
    check_frame_array,
    frame_fields,
)
from xbg.spec.behaviours import BEHAVIOURS
from xbg.spec.errors import DataError
from xbg.spec.robot import RobotSpec
from xbg.spec.timing import TIMING


def create_dataset(root: Path, spec: RobotSpec, *, image_size: int = TIMING.image_size) -> Path:
    """Create (or reopen, if identical) a dataset directory and return its path."""
    root = Path(root)
    header = {
        "schema_version": SCHEMA_VERSION,
        "robot": spec.name,
        "joint_names": list(spec.joint_names),
        "current_joints": list(spec.current_joints),
        "walk_names": list(spec.walk_names),
        "behaviours": list(BEHAVIOURS),
        "image_size": image_size,
        "camera_hz": TIMING.camera_hz,
        "fields": {
            f.name: {"dtype": f.dtype, "shape": list(f.shape), "unit": f.unit, "doc": f.doc}
            for f in frame_fields(spec, image_size).values()
        },
        "created_by": f"xbg {__version__}",
    }
    _open_with_header(root, header, wanted_by="writer")
    return root


def _open_with_header(root: Path, header: dict[str, Any], *, wanted_by: str) -> None:
    """Make ``root`` a dataset with ``header``: created, or reopened if its own header agrees
    on the schema, robot, joints and image size (a DataError naming the first that differs)."""
    (root / EPISODES_DIR).mkdir(parents=True, exist_ok=True)
    path = root / "dataset.json"
    if not path.exists():
        write_json_atomic(path, header)
        return
    existing = json.loads(path.read_text())
    for key in ("schema_version", "robot", "joint_names", "image_size"):
        if existing.get(key) != header.get(key):
            raise DataError(f"existing dataset has {key}={existing.get(key)!r}, {wanted_by} wants {header.get(key)!r}",
                            source=str(path))  # fmt: skip


def link_episodes(source: Path, target: Path) -> Path:
    """Make ``target`` a dataset holding ``source``'s episodes as symbolic links (the same
    header), beside the episodes written into it: a view that adds episodes (relabelled ones)
    without copying or touching the source's. Links already there are kept; an episode of the
    same id that is not a link to the source's is refused. Returns ``target``."""
    source, target = Path(source), Path(target)
    try:
        header = json.loads((source / "dataset.json").read_text())
    except (OSError, ValueError) as exc:
        raise DataError(f"not a readable xbg dataset ({exc})", source=str(source)) from None
    _open_with_header(target, header, wanted_by="the linked dataset")
    for episode in sorted((source / EPISODES_DIR).iterdir()):
        if not episode.is_dir() or episode.name.startswith(TMP_PREFIX):
            continue
        link = target / EPISODES_DIR / episode.name
        if link.is_symlink() and link.resolve() == episode.resolve():
            continue
        if link.exists() or link.is_symlink():
            raise DataError(f"episode {episode.name} is already there and is not a link to {episode}", source=str(target))
        link.symlink_to(episode.resolve(), target_is_directory=True)
    return target


def integrity_record(episode_dir: Path, lengths: dict[str, int]) -> dict[str, Any]:
    """``{"format", "lengths": {array: frames}, "files": {path under frames.zarr: [size, sha256]}}``."""
    store = Path(episode_dir) / "frames.zarr"
    files = {str(p.relative_to(store)): [p.stat().st_size, sha256_file(p)] for p in sorted(store.rglob("*")) if p.is_file()}
    return {"format": INTEGRITY_FORMAT, "lengths": dict(lengths), "files": files}


def remove_stale_temps(root: Path) -> list[Path]:
    """Delete leftovers of killed writers (``episodes/.tmp-*`` not owned by a live process)."""
    removed = []
    for tmp in sorted((Path(root) / EPISODES_DIR).glob(TMP_PREFIX + "*")):
        pid = tmp.name.split("-")[-2] if tmp.name.count("-") >= 3 else ""
        if pid.isdigit() and pid_alive(int(pid)):
            continue
        shutil.rmtree(tmp, ignore_errors=True)
        removed.append(tmp)
    return removed


def _codec(dtype: str) -> BloscCodec:
    """LZ4 in Blosc, byte-shuffled for 16-bit depth. Per 224x224 camera-like frame (one run
    on this project's CPU) against zarr's default zstd: RGB write 1.3 vs 2.5 ms, read 1.6 vs
    1.9 ms; depth write 0.6 vs 1.4 ms, read 1.0 vs 1.6 ms (bitshuffle read 3.0 ms)."""
    shuffle = "shuffle" if np.dtype(dtype).itemsize > 1 else "noshuffle"
    return BloscCodec(cname="lz4", clevel=5, shuffle=shuffle)


class EpisodeWriter:
    """Write one episode: ``append`` frames, then ``close`` (or use as a context manager).

    Args:
        root: dataset directory (created with ``create_dataset``).
        episode_id: directory name of the episode; must not exist yet.
        spec: robot layout the arrays follow.
        meta: JSON-serialisable episode metadata (behaviour, provenance, scene, ...).
        extra_fields: additional per-frame arrays, e.g. simulator state
            ``{"sim_qpos": FrameField(...)}``.
    """

    def __init__(
        self,
        root: Path,
        episode_id: str,
        *,
        spec: RobotSpec,
        meta: dict[str, Any] | None = None,
        extra_fields: dict[str, FrameField] | None = None,
    ) -> None:
        self.root = Path(root)
        header = _read_header(self.root)
        if header["robot"] != spec.name:
            raise DataError(f"dataset is for robot {header['robot']!r}, not {spec.name!r}", source=str(root))
        if "/" in episode_id or episode_id.startswith("."):
            raise ValueError(f"invalid episode id {episode_id!r}")
        self.episode_id = episode_id
        self.spec = spec
        self.meta = dict(meta or {})
        self.fields = {**frame_fields(spec, header["image_size"]), **(extra_fields or {})}
        self.final_path = self.root / EPISODES_DIR / episode_id
        if self.final_path.exists():
            raise DataError("episode already exists", source=str(self.final_path))
        remove_stale_temps(self.root)
        self.tmp_path = self.root / EPISODES_DIR / f"{TMP_PREFIX}{episode_id}-{os.getpid()}-{uuid.uuid4().hex[:8]}"
        self.tmp_path.mkdir()
        self._group = zarr.open_group(self.tmp_path / "frames.zarr", mode="w")
        self._arrays = {name: self._create(name, f) for name, f in self.fields.items()}
        self._buffer: dict[str, list[np.ndarray]] = {name: [] for name in self.fields}
        self._buffered = 0
        self.n_frames = 0
        self._closed = False

    def _create(self, name: str, f: FrameField) -> zarr.Array:
        """Images in chunks of ``IMAGE_CHUNK_FRAMES`` (a window's 46-frame span is 3-4
        chunks), sharded so an episode is not thousands of files; vectors in chunks of
        ``SHARD_FRAMES`` frames, as they are only read whole."""
        image = len(f.shape) >= 2
        return self._group.create_array(
            name,
            shape=(0, *f.shape),
            chunks=(IMAGE_CHUNK_FRAMES if image else SHARD_FRAMES, *f.shape),
            shards=(SHARD_FRAMES, *f.shape) if image else None,
            dtype=f.dtype,
            fill_value=0,
            compressors=_codec(f.dtype),
        )

    # -- writing -------------------------------------------------------------------------------
    def append(self, **frame: Any) -> None:
        """Add one frame; every field of ``self.fields`` must be given (``behaviour_id`` and
        ``segment`` default to -1 and 0)."""
        frame.setdefault("behaviour_id", -1)
        frame.setdefault("segment", 0)
        self.append_many({k: np.asarray(v)[None] for k, v in frame.items()})

    def append_many(self, arrays: dict[str, np.ndarray]) -> None:
        """Add T frames at once: ``arrays[name]`` has shape (T, *field.shape)."""
        if self._closed:
            raise RuntimeError("writer is closed")
        arrays = dict(arrays)
        lengths = {len(np.asarray(v)) for v in arrays.values()}
        if len(lengths) != 1:
            raise DataError(f"fields have different frame counts {sorted(lengths)}", source=self.episode_id)
        (t,) = lengths
        arrays.setdefault("behaviour_id", np.full(t, -1, np.int16))
        arrays.setdefault("segment", np.zeros(t, np.int32))
        missing, unknown = set(self.fields) - set(arrays), set(arrays) - set(self.fields)
        if missing or unknown:
            raise DataError(f"missing fields {sorted(missing)}, unknown fields {sorted(unknown)}", source=self.episode_id)
        for name, f in self.fields.items():
            self._buffer[name].append(check_frame_array(f, arrays[name], source=self.episode_id))
        self._buffered += t
        while self._buffered >= SHARD_FRAMES:
            self._flush(SHARD_FRAMES)

    def _flush(self, n: int) -> None:
        start = self.n_frames
        for name, parts in self._buffer.items():
            block = np.concatenate(parts) if len(parts) > 1 else parts[0]
            arr = self._arrays[name]
            arr.resize((start + n, *arr.shape[1:]))
            arr[start : start + n] = block[:n]
            self._buffer[name] = [block[n:]] if len(block) > n else []
        self._buffered -= n
        self.n_frames += n

    # -- finishing -----------------------------------------------------------------------------
    def close(self, **extra_meta: Any) -> Path:
        """Flush, write ``meta.json``, fsync everything and make the episode visible."""
        if self._closed:
            return self.final_path
        if self._buffered:
            self._flush(self._buffered)
        if self.n_frames == 0:
            self.abort()
            raise DataError("episode has no frames", source=self.episode_id)
        ts = np.asarray(self._arrays["timestamp_s"][:])
        if np.any(np.diff(ts) <= 0):
            bad = int(np.argmax(np.diff(ts) <= 0)) + 1
            self.abort()
            raise DataError("timestamps are not strictly increasing", source=self.episode_id, frame=bad, field="timestamp_s")
        meta = {
            "schema_version": SCHEMA_VERSION,
            "episode_id": self.episode_id,
            "robot": self.spec.name,
            "n_frames": self.n_frames,
            "duration_s": float(ts[-1] - ts[0]) if self.n_frames > 1 else 0.0,
            "extra_fields": {
                name: {"dtype": f.dtype, "shape": list(f.shape), "unit": f.unit, "doc": f.doc}
                for name, f in self.fields.items()
                if name not in frame_fields(self.spec, 1)
            },
            **self.meta,
            **extra_meta,
        }
        write_json_atomic(self.tmp_path / "meta.json", meta)
        write_json_atomic(self.tmp_path / INTEGRITY_FILE, integrity_record(self.tmp_path, {n: a.shape[0] for n, a in self._arrays.items()}))
        fsync_tree(self.tmp_path)
        os.rename(self.tmp_path, self.final_path)
        fsync_dir(self.final_path.parent)
        self._closed = True
        return self.final_path

    def abort(self) -> None:
        """Discard everything written; the episode never becomes visible."""
        self._closed = True
        shutil.rmtree(self.tmp_path, ignore_errors=True)

    def __enter__(self) -> EpisodeWriter:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


def _read_header(root: Path) -> dict[str, Any]:
    path = Path(root) / "dataset.json"
    if not path.exists():
        raise DataError("not a dataset (no dataset.json); create it with create_dataset()", source=str(root))
    header: dict[str, Any] = json.loads(path.read_text())
    if header.get("schema_version") != SCHEMA_VERSION:
        raise DataError(
            f"schema_version {header.get('schema_version')} but this xbg reads {SCHEMA_VERSION}",
            source=str(path),
        )
    return header
