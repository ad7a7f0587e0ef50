"""Atomic writes leave files with the modes the umask gives any new file, not tempfile's private ones."""

from __future__ import annotations

import stat
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest


@pytest.mark.parametrize(("umask", "file_mode", "dir_mode"), [(0o022, 0o644, 0o755), (0o077, 0o600, 0o700)])
def test_atomic_files_and_directories_follow_the_umask(tmp_path: Path, umask: int, file_mode: int, dir_mode: int) -> None:
    script = textwrap.dedent(f"""
        import os
        os.umask({umask})
        from pathlib import Path
        from xbg.dataset.atomic import write_json_atomic
        from xbg.model.manifest import write_dir_atomic
        root = Path({str(tmp_path)!r})
        write_json_atomic(root / "report.json", {{"ok": True}})
        write_dir_atomic(root / "epoch_0", {{"model.safetensors": b"weights"}})
        write_dir_atomic(root / "epoch_0", {{"model.safetensors": b"weights again"}})  # replaced
    """)
    subprocess.run([sys.executable, "-c", script], check=True)
    assert stat.S_IMODE((tmp_path / "report.json").stat().st_mode) == file_mode
    assert stat.S_IMODE((tmp_path / "epoch_0").stat().st_mode) == dir_mode
    assert (tmp_path / "epoch_0" / "model.safetensors").read_bytes() == b"weights again"
    assert stat.S_IMODE((tmp_path / "epoch_0" / "model.safetensors").stat().st_mode) == file_mode
