"""A third party's LeRobot v3 reader, Rerun's (``rerun.experimental.LeRobotReader``), reads the
export: every episode streams its state, action, cameras, task and recording clock, frame for frame,
and becomes a recording the Rerun viewer opens."""

from __future__ import annotations

from pathlib import Path

import pytest

for _module in ("pyarrow", "av", "rerun"):
    pytest.importorskip(_module)

from lerobot_data import LENGTHS  # noqa: E402
from rerun.experimental import LeRobotReader  # noqa: E402

ENTITIES = {"/observation.state", "/action", "/observation.images.head_rgb", "/observation.images.head_depth", "/task",
            "/xbg.timestamp_s"}  # fmt: skip
"""What Rerun 0.47 loads: not yet integer features (``xbg.segment``; it says so in a warning)."""


def test_rerun_reads_every_episode_of_the_export(exported: Path, tmp_path: Path) -> None:
    reader = LeRobotReader(exported)
    assert reader.version == "v3" and reader.episodes() == [0, 1, 2]
    for episode, length in zip(reader.episodes(), LENGTHS.values(), strict=True):
        rows: dict[str, int] = {}
        for chunk in reader.stream(episode):
            rows[str(chunk.entity_path)] = rows.get(str(chunk.entity_path), 0) + chunk.num_rows
        assert ENTITIES <= set(rows), sorted(rows)
        assert rows["/observation.images.head_depth"] == length and rows["/xbg.timestamp_s"] == length
    out = tmp_path / "episode_0.rrd"
    reader.stream(0).write_rrd(str(out), application_id="xbg", recording_id="episode_0")
    assert out.stat().st_size > 1000
