"""``xbg weights import``: without ultralytics it fails with a clear, typed error."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

from xbg.model.weights import MissingDependencyError, import_yolov8_weights
from xbg.spec.errors import CheckpointError


@pytest.mark.skipif(importlib.util.find_spec("ultralytics") is not None, reason="ultralytics is installed")
def test_missing_ultralytics_is_a_clear_error(tmp_path: Path) -> None:
    pt = tmp_path / "yolov8n.pt"
    pt.write_bytes(b"not read")
    with pytest.raises(MissingDependencyError, match="needs ultralytics"):
        import_yolov8_weights(pt, tmp_path / "out.safetensors")
    assert not (tmp_path / "out.safetensors").exists()


def test_missing_input_file_is_named(tmp_path: Path) -> None:
    with pytest.raises(CheckpointError, match="yolov8n.pt"):
        import_yolov8_weights(tmp_path / "yolov8n.pt", tmp_path / "out.safetensors")
