"""Write a recording in the robot-logger layout: ``<rec>/<rec>.mat`` + two PNG folders.

The .mat is MATLAB v7.3 (HDF5 with a 512-byte MATLAB header) laid out as robometry writes
it: a root struct ``robot_logger_device`` with one nested group per channel (``::`` ->
nesting), each leaf holding ``data`` (T, 1, n), ``timestamps`` (T, 1), ``elements_names``
(1, n) object references to uint16 char arrays (L, 1), ``dimensions``,
``units_of_measure`` and ``name``; ``#refs#`` holds the referenced strings; ``log`` holds
text messages. RGB frames are 8-bit PNGs in normal colour order, depth frames 16-bit PNGs in
millimetres, ``img_<k>.png`` with k from 0. Used by the tests (logs this project did not
ingest before) and by ``xbg sim generate --format blf``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np
from PIL import Image

from xbg.ingest import blf_layout as L


@dataclass(kw_only=True)
class BlfChannel:
    """One logged signal: ``data`` (T, n) sampled at ``timestamps_s`` (T,)."""

    path: str
    timestamps_s: np.ndarray
    data: np.ndarray
    names: Sequence[str] | None = None
    unit: str = "n.d."


@dataclass(kw_only=True)
class BlfRecording:
    """Everything one recording holds. Images come from callables so a long recording never
    sits in memory: ``rgb_frame(k) -> uint8 (H, W, 3)``, ``depth_frame(k) -> uint16 (H, W)``."""

    name: str
    channels: list[BlfChannel]
    camera_timestamps_s: np.ndarray
    rgb_frame: Callable[[int], np.ndarray]
    depth_frame: Callable[[int], np.ndarray]
    robot_name: str = "ergoCubSN000"
    log_messages: list[str] = field(default_factory=list)


def _write_string_ref(f: h5py.File, text: str, counter: list[int]) -> h5py.Reference:
    refs = f.require_group("#refs#")
    name = f"s{counter[0]}"
    counter[0] += 1
    ds = refs.create_dataset(name, data=np.array([[ord(c)] for c in text] or [[0]], np.uint16))
    ds.attrs["MATLAB_class"] = np.bytes_("char")
    return ds.ref


def _write_char(group: h5py.Group, name: str, text: str) -> None:
    ds = group.create_dataset(name, data=np.array([[ord(c)] for c in text] or [[0]], np.uint16))
    ds.attrs["MATLAB_class"] = np.bytes_("char")


def _write_cell(f: h5py.File, group: h5py.Group, name: str, items: Sequence[str], counter: list[int]) -> None:
    refs = np.empty((1, len(items)), dtype=h5py.ref_dtype)
    for i, item in enumerate(items):
        refs[0, i] = _write_string_ref(f, item, counter)
    ds = group.create_dataset(name, data=refs)
    ds.attrs["MATLAB_class"] = np.bytes_("cell")


def _write_channel(f: h5py.File, root: h5py.Group, ch: BlfChannel, counter: list[int]) -> None:
    data = np.asarray(ch.data, np.float64)
    if data.ndim == 1:
        data = data[:, None]
    t, n = data.shape
    g = root.require_group(ch.path)
    g.attrs["MATLAB_class"] = np.bytes_("struct")
    g.create_dataset("data", data=data.reshape(t, 1, n))  # MATLAB [n x 1 x T] seen reversed
    g.create_dataset("timestamps", data=np.asarray(ch.timestamps_s, np.float64).reshape(t, 1))
    g.create_dataset("dimensions", data=np.array([[n], [1], [t]], np.float64))
    names = list(ch.names) if ch.names is not None else [f"element_{i}" for i in range(n)]
    _write_cell(f, g, "elements_names", names, counter)
    _write_cell(f, g, "units_of_measure", [ch.unit] * n, counter)
    _write_char(g, "name", ch.path.replace("/", "::"))


def write_mat(path: Path, rec: BlfRecording) -> None:
    """Write the .mat (v7.3) file of ``rec``."""
    counter = [0]
    with h5py.File(path, "w", userblock_size=L.MAT73_HEADER_BYTES) as f:
        root = f.create_group(L.ROOT_GROUP)
        root.attrs["MATLAB_class"] = np.bytes_("struct")
        _write_cell(f, root, "description_list", list(L.LOGGER_JOINTS), counter)
        _write_char(root, "yarp_robot_name", rec.robot_name)
        for ch in rec.channels:
            _write_channel(f, root, ch, counter)
        for cam in (L.CAMERA_RGB, L.CAMERA_DEPTH):
            ts = np.asarray(rec.camera_timestamps_s, np.float64)
            _write_channel(f, root, BlfChannel(path=cam, timestamps_s=ts, data=ts[:, None], names=["timestamp"]), counter)
        log = root.create_group("log/xbg_logger")
        _write_cell(f, log, "text", rec.log_messages or ["recording started"], counter)
    header = b"MATLAB 7.3 MAT-file, Platform: GLNXA64, Created by: xbg blf_writer HDF5 schema 1.00 ."
    with open(path, "r+b") as fh:
        fh.write(header.ljust(116, b" ") + b"\x00" * 8 + b"\x00\x02IM")


def write_blf_recording(root: Path, rec: BlfRecording) -> Path:
    """Write ``root/<name>/<name>.mat`` and both image folders; returns the recording dir."""
    rec_dir = Path(root) / rec.name
    (rec_dir / L.rgb_dir(rec.name)).mkdir(parents=True, exist_ok=True)
    (rec_dir / L.depth_dir(rec.name)).mkdir(parents=True, exist_ok=True)
    write_mat(rec_dir / f"{rec.name}.mat", rec)
    for k in range(len(rec.camera_timestamps_s)):
        Image.fromarray(np.asarray(rec.rgb_frame(k), np.uint8)).save(
            rec_dir / L.rgb_dir(rec.name) / L.image_name(k), compress_level=1
        )
        depth = np.asarray(rec.depth_frame(k), np.uint16)
        Image.fromarray(depth).save(rec_dir / L.depth_dir(rec.name) / L.image_name(k), compress_level=1)
    return rec_dir


def logger_joint_matrix(values: np.ndarray, names: Sequence[str]) -> np.ndarray:
    """Scatter (T, len(names)) values into the (T, 43) logger joint order, zeros elsewhere."""
    out = np.zeros((len(values), len(L.LOGGER_JOINTS)))
    for j, name in enumerate(names):
        out[:, L.LOGGER_JOINTS.index(name)] = values[:, j]
    return out
