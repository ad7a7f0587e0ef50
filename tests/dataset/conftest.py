from __future__ import annotations

from pathlib import Path

import pytest
from dataset_frames import frames

from xbg.dataset import EpisodeWriter, create_dataset
from xbg.spec import ERGOCUB


@pytest.fixture
def make_episode():
    def make(root: Path, episode_id: str, n: int, *, size: int = 16, **meta: object) -> None:
        create_dataset(root, ERGOCUB, image_size=size)
        with EpisodeWriter(root, episode_id, spec=ERGOCUB, meta=dict(meta)) as w:
            w.append_many(frames(n, size))

    return make
