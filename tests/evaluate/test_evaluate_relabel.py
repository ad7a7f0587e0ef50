"""A relabelling round: the policy's own closed-loop frames, with the operator's branch labels."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("mujoco")

from xbg.dataset.reader import Dataset  # noqa: E402
from xbg.dataset.stats import compute_stats  # noqa: E402
from xbg.evaluate.experiment import network_policy  # noqa: E402
from xbg.evaluate.relabel import RelabelConfig, relabel, relabel_jobs  # noqa: E402
from xbg.evaluate.rollout import drive, n_steps  # noqa: E402
from xbg.evaluate.sim_adapter import SimAdapter  # noqa: E402
from xbg.runtime.policy_spec import PolicySpec  # noqa: E402
from xbg.sim.env import rest_pose_rad  # noqa: E402
from xbg.sim.generate import episode_seed  # noqa: E402
from xbg.sim.scene import Scene  # noqa: E402
from xbg.spec.errors import DataError  # noqa: E402
from xbg.spec.robot import ICUB_SIM  # noqa: E402
from xbg.windows.dataset import WindowDataset  # noqa: E402

from evaluate_tiny_checkpoint import tiny_checkpoint  # noqa: E402
from evaluate_torch_threads import one_torch_thread  # noqa: E402, F401

pytestmark = [pytest.mark.gl, pytest.mark.usefixtures("one_torch_thread")]
EVERY = 15


@pytest.fixture
def relabelled(tmp_path: Path) -> tuple[RelabelConfig, list[dict[str, object]], Path]:
    # Trained on RealSense-like depth: relabelling renders the scenes with it unless told otherwise.
    spec = PolicySpec(checkpoint=tiny_checkpoint(tmp_path / "run" / "ck", rest_rad=rest_pose_rad(ICUB_SIM),
                                                 depth_models=["realsense"]))  # fmt: skip
    policy_file = tmp_path / "run" / "policy.json"
    spec.write(policy_file)
    config = RelabelConfig(policy=policy_file, out=tmp_path / "ds", scenes=("handwave",), every_frames=EVERY, progress=False)
    try:
        results = relabel(config)
    except Exception as exc:  # no EGL/OSMesa context on this machine
        if "GL" not in str(exc) and "EGL" not in str(exc):
            raise
        pytest.skip(f"no OpenGL context: {exc}")
    return config, results, tmp_path


def test_a_relabelled_episode_holds_the_policys_own_closed_loop_frames_and_a_label_stream(relabelled) -> None:
    config, results, tmp_path = relabelled
    (job,) = relabel_jobs(config)
    assert [r["episode_id"] for r in results] == [job.episode_id]
    assert job.scene_seed != episode_seed(0, "handwave", 0)  # its own scenes, not the demonstrations'
    episode = Dataset(config.out).episode(job.episode_id)
    scene = Scene.sample("handwave", job.scene_seed, "train")
    frames = n_steps(SimAdapter(ICUB_SIM, render=False), scene) + 1  # the loop's ticks: the reset frame, then one a step
    assert episode.n_frames == frames and episode.meta["relabel"]["stride"] == 3
    assert episode.meta["simulator"]["depth_model"] == "realsense"  # the network's own

    # The branches left the world alone: the frames are what the policy meets without them.
    sim = SimAdapter(ICUB_SIM, image_size=32, depth_model="realsense")
    plain: list[np.ndarray] = []
    policy = network_policy(PolicySpec(checkpoint=tmp_path / "run" / "ck"), "cpu", "icub_sim")
    drive(sim, policy, scene, gate=PolicySpec(checkpoint=tmp_path / "run" / "ck").gate,
          on_tick=lambda t: plain.append(np.asarray(t.obs.joint_pos_rad, np.float32)))  # fmt: skip
    assert np.array_equal(episode.load("joint_pos_rad"), np.stack(plain))

    at, label = episode.relabels()  # type: ignore[misc]
    expected_at = (np.arange(frames) % EVERY == 0) & (np.arange(frames) <= frames - 1 - 30)
    assert np.array_equal(at, expected_at) and results[0]["labelled"] == int(expected_at.sum())
    assert label.shape == (frames, 10, 24) and not label[~at].any()
    # A label starts where the robot is and moves on from there as the operator drives.
    joints = episode.load("joint_pos_rad")
    first = np.flatnonzero(at)[4]
    assert np.abs(label[first, 0, :21] - joints[first]).max() < 0.1

    # Training windows: at the labelled frames with a full history, the labels their targets.
    wds = WindowDataset(Dataset(config.out), [job.episode_id], compute_stats(Dataset(config.out).episodes, ICUB_SIM))
    assert wds.index[:, 1].tolist() == [k for k in np.flatnonzero(at).tolist() if k >= 45]


def test_a_kept_episode_of_another_policy_is_refused(relabelled) -> None:
    config, _, tmp_path = relabelled
    other = PolicySpec(checkpoint=tiny_checkpoint(tmp_path / "other" / "ck", rest_rad=rest_pose_rad(ICUB_SIM), seed=1))
    other.write(tmp_path / "other" / "policy.json")
    from dataclasses import replace

    with pytest.raises(DataError, match="kept relabelled episode"):
        relabel(replace(config, policy=tmp_path / "other" / "policy.json"))
    assert relabel(config) == []  # the same round again: kept, nothing new


def test_the_label_gap_is_the_policys_distance_from_the_operators_answer_one_second_on() -> None:
    from xbg.evaluate.relabel import label_gap

    states = np.zeros((50, 24))
    at = np.zeros(50, bool)
    at[[0, 10, 30]] = True  # frame 30's horizon (frame 60) lies past the episode: not counted
    labels = np.zeros((50, 10, 24), np.float32)
    labels[0, -1, 7:21] = 0.2  # every arm joint 0.2 rad off at frame 30
    labels[10, -1, 21] = 0.5
    gap = label_gap(states, at, labels, stride=3)
    assert gap["arms_rad"] == pytest.approx(0.1) and gap["walk_forward"] == pytest.approx(0.25)
    assert label_gap(states, np.zeros(50, bool), labels, stride=3) == {"arms_rad": None, "walk_forward": None}


def test_a_round_renders_the_networks_depth_else_its_datasets_and_refuses_another(tmp_path: Path) -> None:
    """A network trained before checkpoints recorded their depth relabels into its RealSense
    demonstrations with RealSense depth; exact episodes in that dataset are refused before any
    scene is driven (a network trained on both records a mix, and is then evaluated on exact)."""
    import json

    from xbg.dataset import create_dataset
    from xbg.dataset.schema import SCHEMA_VERSION
    from xbg.evaluate.relabel import relabel_depth_model

    unrecorded = tiny_checkpoint(tmp_path / "old", rest_rad=rest_pose_rad(ICUB_SIM))
    sensor = tiny_checkpoint(tmp_path / "new", rest_rad=rest_pose_rad(ICUB_SIM), depth_models=["realsense"])
    root = tmp_path / "ds"
    create_dataset(root, ICUB_SIM, image_size=32)
    assert relabel_depth_model(unrecorded, root) == ("exact", "the network records none")
    assert relabel_depth_model(sensor, root) == ("realsense", "as the network's demonstrations")
    (root / "episodes" / "sim-walk-00000").mkdir(parents=True)
    meta = {"schema_version": SCHEMA_VERSION, "episode_id": "sim-walk-00000", "simulator": {"depth_model": "realsense"}}
    (root / "episodes" / "sim-walk-00000" / "meta.json").write_text(json.dumps(meta))
    assert relabel_depth_model(unrecorded, root) == ("realsense", "the network records none: as the dataset's episodes")

    policy_file = tmp_path / "policy.json"
    PolicySpec(checkpoint=unrecorded).write(policy_file)
    config = RelabelConfig(policy=policy_file, out=root, scenes=("handwave",), depth_model="exact", progress=False)
    with pytest.raises(DataError, match="pass --depth-model realsense"):
        relabel(config)
    assert sorted(p.name for p in (root / "episodes").iterdir()) == ["sim-walk-00000"]
