"""Demonstration generation: bit-identical from the seed, written in the dataset format."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from xbg.sim.generate import EpisodeJob, GenerateConfig, episode_seed, generate, jobs, rollout


def _arrays(job: EpisodeJob, *, render: bool, n: int) -> dict[str, np.ndarray]:
    frames = []
    for i, (frame, _env) in enumerate(rollout(job, image_size=24, appearance="train", render=render)):
        frames.append(frame)
        if i + 1 == n:
            break
    return {k: np.stack([f[k] for f in frames]) for k in frames[0]}


def test_same_seed_gives_bit_identical_state() -> None:
    job = EpisodeJob(episode_id="x", behaviour="payload_reception", scene_seed=episode_seed(0, "payload_reception", 0))
    a, b = _arrays(job, render=False, n=150), _arrays(job, render=False, n=150)
    for name in a:
        assert np.array_equal(a[name], b[name]), name
    other = EpisodeJob(episode_id="y", behaviour="payload_reception", scene_seed=episode_seed(1, "payload_reception", 0))
    assert not np.array_equal(a["sim_qpos"], _arrays(other, render=False, n=150)["sim_qpos"])


@pytest.mark.gl
def test_same_seed_gives_bit_identical_images(gl_context: None) -> None:
    job = EpisodeJob(episode_id="x", behaviour="handwave", scene_seed=episode_seed(3, "handwave", 0))
    a, b = _arrays(job, render=True, n=40), _arrays(job, render=True, n=40)
    assert np.array_equal(a["rgb"], b["rgb"]) and np.array_equal(a["depth_mm"], b["depth_mm"])


def test_jobs_are_seeded_per_behaviour_and_index() -> None:
    cfg = GenerateConfig(out="unused", behaviours=("handwave", "idle"), episodes=2, seed=7)
    listed = jobs(cfg)
    assert [j.episode_id for j in listed] == ["sim-handwave-00000", "sim-handwave-00001", "sim-idle-00000", "sim-idle-00001"]
    assert len({j.scene_seed for j in listed}) == 4
    assert listed == jobs(GenerateConfig(out="elsewhere", behaviours=("handwave", "idle"), episodes=2, seed=7, workers=2))
    with pytest.raises(ValueError, match="unknown behaviours"):
        GenerateConfig(out="x", behaviours=("dance",))


@pytest.mark.gl
def test_generate_writes_a_labelled_dataset(tmp_path: Path, gl_context: None) -> None:
    from xbg.dataset import Dataset
    from xbg.spec.behaviours import behaviour_id

    results = generate(GenerateConfig(out=tmp_path / "ds", behaviours=("idle",), episodes=1, seed=0, image_size=24,
                                      progress=False))  # fmt: skip
    assert len(results) == 1 and results[0]["success"]
    ds = Dataset(tmp_path / "ds")
    (ep,) = ds.episodes
    assert ep.meta["behaviour"] == "idle" and ep.meta["seed"] == episode_seed(0, "idle", 0)
    assert ep.meta["scene"]["segments"][0]["behaviour"] == "idle"
    assert ep["rgb"].shape == (ep.n_frames, 24, 24, 3)
    assert set(ep.load("behaviour_id").tolist()) == {behaviour_id("idle")}
    assert ep.load("sim_qpos").shape[0] == ep.n_frames
    # Running again keeps the finished episode and writes nothing new.
    assert generate(GenerateConfig(out=tmp_path / "ds", behaviours=("idle",), episodes=1, seed=0, image_size=24,
                                   progress=False)) == []  # fmt: skip
