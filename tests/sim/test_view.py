"""``xbg sim view``: side-by-side frames and a GIF that reads back."""

from __future__ import annotations

from pathlib import Path

import pytest
from PIL import Image

from xbg.sim.scene import Scene
from xbg.sim.view import render_episode, write_video


@pytest.mark.gl
def test_view_writes_a_side_by_side_gif(tmp_path: Path, gl_context: None) -> None:
    frames = render_episode(Scene.sample("idle", 0), image_size=24, every=2, max_frames=12)
    assert len(frames) == 6 and frames[0].shape == (240, 240 + 320, 3)
    path = write_video(frames, tmp_path / "v.gif", fps=15.0)
    with Image.open(path) as gif:
        assert gif.n_frames == 6 and gif.size == (560, 240)
    with pytest.raises(ValueError, match="unsupported video format"):
        write_video(frames, tmp_path / "v.avi")
