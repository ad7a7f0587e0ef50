"""Artefact directories with a sha256 manifest, written atomically.

A directory artefact (checkpoint, training state) is written to a temporary sibling, every
file and the directory are fsynced, and it is renamed into place, so a reader sees the old
or the new directory, never a half-written one. ``manifest.json`` lists the sha256 and size
of every other file; ``verify_manifest`` is the first thing a loader does.
"""

from __future__ import annotations

import ctypes
import errno
import hashlib
import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

from xbg.dataset.atomic import DIR_MODE, fsync_dir, fsync_tree, pid_alive, sha256_file
from xbg.spec.errors import CheckpointError

MANIFEST = "manifest.json"
MANIFEST_FORMAT = "xbg-manifest-1"


def _exchange(a: Path, b: Path) -> bool:
    """Swap the paths ``a`` and ``b`` in one atomic step (Linux ``renameat2(RENAME_EXCHANGE)``);
    False where the system or the file system cannot."""
    libc = ctypes.CDLL(None, use_errno=True)
    renameat2 = getattr(libc, "renameat2", None)
    if renameat2 is None:
        return False
    at_fdcwd, rename_exchange = -100, 2
    if renameat2(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.EINVAL, errno.ENOSYS, errno.ENOTSUP):
        return False
    raise OSError(err, os.strerror(err), str(a))


def remove_stale_siblings(final: Path) -> list[Path]:
    """Delete what a killed ``write_dir_atomic`` of ``final`` left beside it (its temporary
    and old directories, named with the writing process's id) when that process is gone."""
    removed = []
    for path in sorted(final.parent.glob(f".{final.name}.*")):
        pid = path.name[len(final.name) + 2 :].split(".", 1)[0]
        if pid.isdigit() and not pid_alive(int(pid)):
            shutil.rmtree(path, ignore_errors=True)
            removed.append(path)
    return removed


def write_dir_atomic(final: Path, files: dict[str, bytes]) -> Path:
    """Write ``files`` (name -> content) plus a manifest as the directory ``final``.

    An existing ``final`` is replaced in one atomic step where the system allows (Linux:
    the complete, fsynced new directory and the old one swap names), so a reader or a crash
    sees the old directory or the new one, never none; elsewhere the old one is moved aside
    first. Leftovers of a killed writer are removed (``remove_stale_siblings``).
    """
    final = Path(final)
    final.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_siblings(final)
    tmp = Path(tempfile.mkdtemp(dir=final.parent, prefix=f".{final.name}.{os.getpid()}.", suffix=".tmp"))
    try:
        os.chmod(tmp, DIR_MODE)
        entries: dict[str, dict[str, Any]] = {}
        for name, data in files.items():
            if "/" in name or name == MANIFEST:
                raise ValueError(f"invalid artefact file name {name!r}")
            (tmp / name).write_bytes(data)
            entries[name] = {"sha256": hashlib.sha256(data).hexdigest(), "size": len(data)}
        manifest = {"format": MANIFEST_FORMAT, "files": entries}
        (tmp / MANIFEST).write_text(json.dumps(manifest, indent=2, sort_keys=True) + "\n")
        fsync_tree(tmp)
        old = None
        if final.exists() and _exchange(tmp, final):
            old = tmp  # the swap left the old directory under the temporary name
        else:
            if final.exists():  # no atomic swap here: the old directory steps aside first
                old = final.parent / f".{final.name}.{os.getpid()}.old"
                os.replace(final, old)
            os.replace(tmp, final)
        fsync_dir(final.parent)
        if old is not None:
            shutil.rmtree(old)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return final


def verify_manifest(root: Path, *, required: tuple[str, ...] = ()) -> dict[str, dict[str, Any]]:
    """Check every file listed in ``root/manifest.json`` (size, then sha256).

    Raises:
        CheckpointError: missing directory, manifest, listed or required file; a size or
            hash mismatch (truncation, flipped byte).
    """
    root = Path(root)
    path = root / MANIFEST
    if not root.exists():
        raise CheckpointError(f"{root}: no such checkpoint or artefact directory")
    if not path.is_file():
        raise CheckpointError(f"{root}: no {MANIFEST}; not an xbg artefact directory (or it is incomplete)")
    try:
        manifest = json.loads(path.read_text())
        entries: dict[str, dict[str, Any]] = manifest["files"]
    except (ValueError, KeyError, TypeError) as exc:
        raise CheckpointError(f"{path}: unreadable manifest ({exc})") from None
    for name in required:
        if name not in entries:
            raise CheckpointError(f"{path}: required file {name!r} is not listed")
    for name, entry in entries.items():
        file = root / name
        if not file.is_file():
            raise CheckpointError(f"{file}: listed in the manifest but missing")
        size = file.stat().st_size
        if size != entry["size"]:
            raise CheckpointError(f"{file}: size {size} bytes, manifest says {entry['size']} (truncated or replaced)")
        if sha256_file(file) != entry["sha256"]:
            raise CheckpointError(f"{file}: sha256 does not match the manifest (corrupted)")
    return entries
