from __future__ import annotations

from pathlib import Path

import pytest

from xbg.ingest.synthetic import SyntheticLogConfig, write_synthetic_log


@pytest.fixture
def small_log(tmp_path: Path):
    """Write a small synthetic recording (160x120 PNGs) under tmp_path/logs; returns its dir."""

    def make(**overrides: object) -> Path:
        cfg = SyntheticLogConfig(**({"width_px": 160, "height_px": 120, "duration_s": 3.0} | overrides))
        return write_synthetic_log(tmp_path / "logs", cfg)

    return make
