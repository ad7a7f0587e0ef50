"""Demonstration generation: bit-identical from the seed, written in the dataset format."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from xbg.sim.expert import ExpertConfig
from xbg.sim.generate import (
    RETIRED_OPERATOR_SETTINGS,
    EpisodeJob,
    GenerateConfig,
    check_depth_model,
    check_kept_episode,
    dataset_depth_models,
    episode_seed,
    generate,
    jobs,
    operator_settings,
    rollout,
)
from xbg.spec.errors import DataError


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


def test_sequence_jobs_are_chained_scenes_of_their_own() -> None:
    chained = jobs(GenerateConfig(out="x", scene="sequence", episodes=2, seed=7))
    assert [(j.episode_id, j.behaviour) for j in chained] == [("sim-sequence-00000", "sequence"), ("sim-sequence-00001", "sequence")]
    single = jobs(GenerateConfig(out="x", episodes=2, seed=7))
    assert len({j.scene_seed for j in chained + single}) == len(chained + single)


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
    assert ep.meta["expert"]["config"] == operator_settings()
    # Running again keeps the finished episode and writes nothing new.
    assert generate(GenerateConfig(out=tmp_path / "ds", behaviours=("idle",), episodes=1, seed=0, image_size=24,
                                   progress=False)) == []  # fmt: skip
    # Extending it with another seed would keep episode 0 of seed 0 among seed 1's: refused, nothing written.
    with pytest.raises(DataError, match="sim-idle-00000.*seed="):
        generate(GenerateConfig(out=tmp_path / "ds", behaviours=("idle",), episodes=2, seed=1, image_size=24, progress=False))
    assert [e.episode_id for e in Dataset(tmp_path / "ds").episodes] == ["sim-idle-00000"]


def test_a_kept_episode_must_record_the_settings_it_would_be_generated_with() -> None:
    job = EpisodeJob(episode_id="sim-walk-00003", behaviour="walk", scene_seed=episode_seed(0, "walk", 3))
    same = {"seed": job.scene_seed, "appearance": "train", "operator": operator_settings(), "depth_model": "realsense"}
    check_kept_episode(Path("ep"), same, job, appearance="train")  # nothing to refuse
    older_operator = {**same, "operator": {**operator_settings(), "follow_m": 0.9, "follow_feedforward": 0.0}}
    with pytest.raises(DataError, match=r"^ep: .*operator follow_feedforward=0.0, now 1.0; operator follow_m=0.9, now 1.1"):
        check_kept_episode(Path("ep"), older_operator, job, appearance="train")
    with pytest.raises(DataError, match="no operator recorded"):
        check_kept_episode(Path("ep"), {**same, "operator": None}, job, appearance="train")
    with pytest.raises(DataError, match="appearance='train', now 'heldout'"):
        check_kept_episode(Path("ep"), same, job, appearance="heldout")
    # A dataset generated with other operator settings is not extended with the defaults, nor the reverse.
    pausing = ExpertConfig(catch_up_fraction=1.0)
    (paused_job,) = jobs(GenerateConfig(out="ds", behaviours=("walk",), operator=pausing))
    assert paused_job.operator == pausing
    with pytest.raises(DataError, match=r"operator catch_up_fraction=0.5, now 1.0"):
        check_kept_episode(Path("ep"), same, paused_job, appearance="train")
    check_kept_episode(Path("ep"), {**same, "operator": operator_settings(pausing), "seed": paused_job.scene_seed},
                       paused_job, appearance="train")  # fmt: skip


def test_a_kept_episode_must_have_the_depth_model_it_would_be_generated_with() -> None:
    (sensor_job,) = jobs(GenerateConfig(out="ds", behaviours=("walk",), episodes=1, depth_model="realsense"))
    assert sensor_job.depth_model == "realsense"
    same = {"seed": sensor_job.scene_seed, "appearance": "train", "operator": operator_settings()}
    check_kept_episode(Path("ep"), {**same, "depth_model": "realsense"}, sensor_job, appearance="train")
    # An older xbg recorded no depth model: its depth was exact.
    with pytest.raises(DataError, match="depth_model='exact', now 'realsense'"):
        check_kept_episode(Path("ep"), same, sensor_job, appearance="train")
    (exact_job,) = jobs(GenerateConfig(out="ds", behaviours=("walk",), episodes=1, depth_model="exact"))
    check_kept_episode(Path("ep"), same, exact_job, appearance="train")
    assert GenerateConfig(out="ds").depth_model == "realsense"  # the robot's sensor, by default
    with pytest.raises(ValueError, match="unknown depth model 'kinect'"):
        GenerateConfig(out="ds", depth_model="kinect")


def _episode_meta(root: Path, episode_id: str, simulator: dict[str, object] | None) -> None:
    """An episode directory holding only its ``meta.json`` (all these readers look at)."""
    import json

    from xbg.dataset.schema import SCHEMA_VERSION

    (root / "episodes" / episode_id).mkdir(parents=True)
    meta = {"schema_version": SCHEMA_VERSION, "episode_id": episode_id, **({"simulator": simulator} if simulator else {})}
    (root / "episodes" / episode_id / "meta.json").write_text(json.dumps(meta))


def test_episodes_of_another_depth_model_than_the_datasets_are_refused_before_any_is_written(tmp_path: Path) -> None:
    from xbg.dataset import create_dataset
    from xbg.spec.robot import ICUB_SIM

    root = tmp_path / "ds"
    create_dataset(root, ICUB_SIM, image_size=24)
    assert dataset_depth_models(root) == {}
    check_depth_model(root, "exact")  # an empty dataset takes either
    _episode_meta(root, "sim-walk-00001", {"image_size": 24, "depth_model": "realsense"})
    _episode_meta(root, "sim-walk-00000", {"image_size": 24, "depth_model": "realsense"})
    _episode_meta(root, "robot-log-00000", None)  # a real robot's: the sensor's depth, no model
    assert dataset_depth_models(root) == {"realsense": "sim-walk-00000"}
    check_depth_model(root, "realsense")
    with pytest.raises(DataError, match=r"realsense depth \(episode sim-walk-00000\), and these would have exact: "
                                        r"pass --depth-model realsense"):  # fmt: skip
        generate(GenerateConfig(out=str(root), behaviours=("handwave",), episodes=1, image_size=24, depth_model="exact", progress=False))
    assert sorted(p.name for p in (root / "episodes").iterdir()) == ["robot-log-00000", "sim-walk-00000", "sim-walk-00001"]
    _episode_meta(root, "sim-idle-00000", {"image_size": 24})  # before the record: exact
    assert dataset_depth_models(root) == {"exact": "sim-idle-00000", "realsense": "sim-walk-00000"}
    with pytest.raises(DataError, match="exact depth"):
        check_depth_model(root, "realsense")


def test_an_episode_that_recorded_a_retired_operator_setting_is_kept_only_at_the_value_now_fixed() -> None:
    # The operator that had these settings at these values is today's operator: its episodes
    # are kept. One recorded with another value came from an operator that no longer exists.
    job = EpisodeJob(episode_id="sim-walk-00003", behaviour="walk", scene_seed=episode_seed(0, "walk", 3))
    older = {"seed": job.scene_seed, "appearance": "train", "operator": {**operator_settings(), **RETIRED_OPERATOR_SETTINGS},
             "depth_model": job.depth_model}
    check_kept_episode(Path("ep"), older, job, appearance="train")
    glancing = {**older, "operator": {**older["operator"], "glance_while_following": True}}
    with pytest.raises(DataError, match="operator glance_while_following=True, now None"):
        check_kept_episode(Path("ep"), glancing, job, appearance="train")
    assert not set(RETIRED_OPERATOR_SETTINGS) & set(operator_settings())


def test_a_rollout_runs_the_operator_its_job_names() -> None:
    from xbg.sim.measures import farthest_follow_m

    def farthest(operator: ExpertConfig | None) -> float | None:
        job = EpisodeJob(episode_id="sim-walk-00000", behaviour="walk", scene_seed=101, operator=operator)
        *_, (_frame, env) = rollout(job, image_size=24, appearance="train", render=False)
        return farthest_follow_m(env.scene, env.trial_log())

    near_m = farthest(ExpertConfig(catch_up_fraction=0.0))
    far_m = farthest(ExpertConfig(catch_up_fraction=1.0, catch_up_from_m=(1.7, 2.0)))
    assert near_m is not None and far_m is not None and near_m < 1.8 < 1.9 < far_m


def test_a_resumed_blf_generation_refuses_a_recording_of_another_seed(tmp_path: Path) -> None:
    import json

    from xbg.sim.blf_export import generate_blf

    config = GenerateConfig(out=tmp_path, behaviours=("idle",), episodes=1, seed=0, format="blf", progress=False)
    (job,) = jobs(config)
    (tmp_path / job.episode_id).mkdir()
    (tmp_path / job.episode_id / f"{job.episode_id}.mat").write_bytes(b"")
    scene = {"seed": episode_seed(1, "idle", 0), "appearance": "train", "expert_config": operator_settings(),
             "depth_model": job.depth_model}
    (tmp_path / job.episode_id / "scene.json").write_text(json.dumps(scene))
    with pytest.raises(DataError, match="scene.json: kept episode was generated with other settings: seed="):
        generate_blf(tmp_path, config)
    (tmp_path / job.episode_id / "scene.json").write_text(json.dumps({**scene, "seed": job.scene_seed}))
    assert generate_blf(tmp_path, config) == []  # the same settings: kept, nothing to write
