"""``--format blf`` recordings round-trip through the real ingestion path."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from xbg.sim.blf_export import record_episode
from xbg.sim.generate import EpisodeJob, episode_seed, rollout


@pytest.mark.gl
@pytest.mark.slow
def test_blf_recording_ingests_to_the_simulated_signals(tmp_path: Path, gl_context: None) -> None:
    from xbg.dataset import Dataset
    from xbg.ingest.ingest import ingest
    from xbg.spec.robot import ICUB_SIM

    job = EpisodeJob(episode_id="sim-idle-00000", behaviour="idle", scene_seed=episode_seed(0, "idle", 0))
    summary = record_episode(tmp_path / "logs", job, image_size=24, appearance="train")
    assert summary["success"]
    ingest(tmp_path / "logs", tmp_path / "ds", spec=ICUB_SIM, image_size=24, behaviour="idle")
    (ep,) = Dataset(tmp_path / "ds").episodes
    direct = [f for f, _env in rollout(job, image_size=24, appearance="train")]
    t_sim = np.array([float(f["timestamp_s"]) for f in direct])
    q_sim = np.stack([f["joint_pos_rad"] for f in direct])
    t_ing = ep.load("timestamp_s") - 1000.0
    idx = np.searchsorted(t_sim, t_ing - 1e-6)
    assert np.allclose(t_sim[idx], t_ing, atol=1e-6)
    assert np.allclose(ep.load("joint_pos_rad"), q_sim[idx], atol=2e-3)  # 100 Hz samples interpolated at 30 Hz
    rgb_sim = np.stack([f["rgb"] for f in direct])
    assert np.array_equal(ep["rgb"][:], rgb_sim[idx])
