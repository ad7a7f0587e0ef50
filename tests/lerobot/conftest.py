from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

from lerobot_data import LENGTHS, SIZE, episode_frames  # noqa: E402

from xbg.dataset import EpisodeWriter, create_dataset  # noqa: E402
from xbg.spec import ERGOCUB  # noqa: E402


@pytest.fixture(scope="session")
def tiny_dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("xbg") / "dataset"
    create_dataset(root, ERGOCUB, image_size=SIZE)
    for seed, (episode_id, n) in enumerate(LENGTHS.items()):
        with EpisodeWriter(root, episode_id, spec=ERGOCUB, meta={"source": "test", "behaviour": "sequence",
                                                                  "sync_report": {"dropped": seed}}) as w:
            w.append_many(episode_frames(n, seed))
    return root


@pytest.fixture(scope="session")
def exported(tiny_dataset: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    from xbg.lerobot.export import ExportConfig, export_lerobot

    out = tmp_path_factory.mktemp("lerobot") / "v3"
    export_lerobot(tiny_dataset, out, config=ExportConfig(episodes_per_file=2))
    return out
