"""Read robot-logger recordings (MATLAB v7.3 = HDF5) without trusting their structure.

Fixes the reference parser's silent failure modes (docs/reference-code.md): no bare
``except`` (a broken channel is an error naming it), channels are selected by their exact
path, not by a substring of their first column, a leaf without ``elements_names`` gets
default names instead of the previous leaf's, and images are indexed from 0 as written.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from xbg.ingest import blf_layout as L
from xbg.spec.errors import DataError


@dataclass(frozen=True, kw_only=True)
class Channel:
    """One logged signal: ``data`` (T, n) float64 at ``timestamps_s`` (T,)."""

    path: str
    timestamps_s: np.ndarray
    data: np.ndarray
    names: tuple[str, ...]

    def columns(self, names: tuple[str, ...], *, source: str) -> np.ndarray:
        """The (T, len(names)) columns called ``names``, in that order."""
        index = {n: i for i, n in enumerate(self.names)}
        missing = [n for n in names if n not in index]
        if missing:
            raise DataError(f"channel {self.path!r} lacks elements {missing}", source=source, field=self.path)
        return self.data[:, [index[n] for n in names]]


@dataclass(frozen=True, kw_only=True)
class Recording:
    """A recording directory: the .mat channels and the two image folders."""

    name: str
    directory: Path
    mat_path: Path
    channels: dict[str, Channel]

    @property
    def rgb_dir(self) -> Path:
        return self.directory / L.rgb_dir(self.name)

    @property
    def depth_dir(self) -> Path:
        return self.directory / L.depth_dir(self.name)

    def channel(self, path: str) -> Channel:
        try:
            return self.channels[path]
        except KeyError:
            raise DataError(
                f"no channel {path!r} (found: {', '.join(sorted(self.channels)) or 'none'})",
                source=str(self.mat_path),
                field=path,
            ) from None


def _decode_char(f: h5py.File, obj: h5py.Dataset | h5py.Reference) -> str:
    ds = f[obj] if isinstance(obj, h5py.Reference) else obj
    codes = np.asarray(ds[()]).reshape(-1)
    return "".join(chr(int(c)) for c in codes if int(c) != 0)


def _read_leaf(f: h5py.File, group: h5py.Group, path: str, source: str) -> Channel:
    try:
        data = np.asarray(group["data"][()], np.float64)
        ts = np.asarray(group["timestamps"][()], np.float64).reshape(-1)
    except (KeyError, OSError, ValueError, TypeError) as exc:
        raise DataError(f"unreadable channel ({exc})", source=source, field=path) from exc
    if data.ndim == 3:
        data = data.reshape(data.shape[0], -1)  # (T, 1, n) -> (T, n)
    elif data.ndim == 1:
        data = data[:, None]
    if data.shape[0] != ts.shape[0]:
        raise DataError(f"data has {data.shape[0]} samples but timestamps {ts.shape[0]}", source=source, field=path)
    if "elements_names" in group:
        try:
            refs = np.asarray(group["elements_names"][()]).reshape(-1)
            names = tuple(_decode_char(f, r) for r in refs)
        except (KeyError, OSError, ValueError, TypeError) as exc:
            raise DataError(f"unreadable elements_names ({exc})", source=source, field=path) from exc
    else:
        names = tuple(f"element_{i}" for i in range(data.shape[1]))
    if len(names) != data.shape[1]:
        raise DataError(f"{len(names)} element names for {data.shape[1]} columns", source=source, field=path)
    return Channel(path=path, timestamps_s=ts, data=data, names=names)


def read_mat(mat_path: Path) -> dict[str, Channel]:
    """Every leaf channel under the root struct, keyed by path (``joints_state/positions``)."""
    source = str(mat_path)
    try:
        f = h5py.File(mat_path, "r")
    except OSError as exc:
        raise DataError(f"not a readable MATLAB v7.3 / HDF5 file ({exc}); truncated or v5 .mat?", source=source) from exc
    with f:
        roots = [k for k in f.keys() if k not in L.SKIPPED_GROUPS and isinstance(f[k], h5py.Group)]
        if len(roots) != 1:
            raise DataError(f"expected one root struct (e.g. {L.ROOT_GROUP!r}), found {roots}", source=source)
        root = f[roots[0]]
        channels: dict[str, Channel] = {}

        def visit(group: h5py.Group, prefix: str) -> None:
            if "data" in group and "timestamps" in group:
                channels[prefix] = _read_leaf(f, group, prefix, source)
                return
            for key in group.keys():
                child = group[key]
                if isinstance(child, h5py.Group) and key not in L.SKIPPED_GROUPS:
                    visit(child, f"{prefix}/{key}" if prefix else key)

        try:
            visit(root, "")
        except (OSError, RuntimeError, KeyError) as exc:
            raise DataError(f"HDF5 structure unreadable ({exc}); truncated file?", source=source) from exc
    return channels


def find_recordings(log_dir: Path) -> list[Path]:
    """Recording directories under ``log_dir`` (a dir holding ``<name>/<name>.mat``), or
    ``log_dir`` itself if it is one."""
    log_dir = Path(log_dir)
    if (log_dir / f"{log_dir.name}.mat").exists():
        return [log_dir]
    found = sorted(p for p in log_dir.iterdir() if p.is_dir() and (p / f"{p.name}.mat").exists())
    if not found:
        raise DataError("no recordings found (expected <name>/<name>.mat)", source=str(log_dir))
    return found


def open_recording(directory: Path) -> Recording:
    directory = Path(directory)
    name = directory.name
    mat_path = directory / f"{name}.mat"
    if not mat_path.exists():
        raise DataError("missing .mat file", source=str(mat_path))
    return Recording(name=name, directory=directory, mat_path=mat_path, channels=read_mat(mat_path))
