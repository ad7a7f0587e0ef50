"""Open-loop predictions on recorded episodes pair each window with its training target."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from xbg.dataset.reader import Dataset
from xbg.dataset.stats import compute_stats
from xbg.dataset.writer import EpisodeWriter, create_dataset
from xbg.evaluate.offline_predict import offline_metrics, predict_episode
from xbg.model.checkpoint import save_checkpoint
from xbg.model.config import ModelConfig
from xbg.model.xbg_net import XBGNet
from xbg.runtime.runner import PolicyRunner
from xbg.spec.errors import DataError
from xbg.spec.robot import ICUB_SIM

from evaluate_torch_threads import one_torch_thread  # noqa: F401

N_FRAMES = 90


def _dataset(root: Path) -> Dataset:
    create_dataset(root, ICUB_SIM, image_size=32)
    rng = np.random.default_rng(0)
    for e, segments in enumerate((np.zeros(N_FRAMES), np.repeat([0, 1], N_FRAMES // 2))):
        with EpisodeWriter(root, f"ep{e}", spec=ICUB_SIM, meta={"behaviour": "handwave"}) as w:
            w.append_many({
                "timestamp_s": np.arange(N_FRAMES) / 30.0 + 10.0 * segments,  # a gap starts segment 1
                "rgb": rng.integers(0, 255, (N_FRAMES, 32, 32, 3), dtype=np.uint8),
                "depth_mm": rng.integers(500, 3000, (N_FRAMES, 32, 32), dtype=np.uint16),
                "joint_pos_rad": (0.1 * rng.standard_normal((N_FRAMES, 21))).astype(np.float32),
                "motor_current": rng.standard_normal((N_FRAMES, 8)).astype(np.float32),
                "walk_goal": rng.uniform(-1, 1, (N_FRAMES, 3)).astype(np.float32),
                "behaviour_id": np.zeros(N_FRAMES, np.int16),
                "segment": segments.astype(np.int32),
            })  # fmt: skip
    return Dataset(root)


@pytest.fixture
def setup(tmp_path: Path, one_torch_thread: None) -> tuple[Dataset, Path]:  # noqa: F811 (the fixture imported above)
    ds = _dataset(tmp_path / "ds")
    torch.manual_seed(0)
    model = XBGNet(ModelConfig(preset="custom", image_size=32, hidden=16, depth_channels=(4, 4, 4, 4, 4, 4, 8)))
    stats = compute_stats(ds.episodes, ICUB_SIM)
    ck = save_checkpoint(tmp_path / "ck", model, stats=stats, spec=ICUB_SIM, epoch=0, train_episodes=[],
                         val_episodes=["ep0", "ep1"], summary={})  # fmt: skip
    return ds, ck


def test_predictions_pair_windows_with_lookahead_targets(setup: tuple[Dataset, Path]) -> None:
    ds, ck = setup
    runner = PolicyRunner.from_checkpoint(ck, spec=ICUB_SIM)
    pred, target = predict_episode(runner, ds.episode("ep0"))
    # Frames 45..59 have a full 46-frame window and a target 30 frames later.
    assert pred.shape == target.shape == (N_FRAMES - 45 - 30, 24)
    ep = ds.episode("ep0")
    assert np.allclose(target[0, :21], ep.load("joint_pos_rad")[75]) and np.allclose(target[-1, 21:], ep.load("walk_goal")[-1])
    assert np.isfinite(pred).all()
    # Two 45-frame segments: no segment holds a 46-frame window, so nothing to score.
    with pytest.raises(DataError, match="full window"):
        predict_episode(runner, ds.episode("ep1"))


def test_offline_metrics_on_validation_episodes(setup: tuple[Dataset, Path]) -> None:
    ds, ck = setup
    out = offline_metrics(ck, ds.root, episode_ids=["ep0"])
    assert set(out["overall"]["groups"]) == {"arms", "head_torso", "walk"}
    assert out["episodes"]["ep0"]["frames"] == N_FRAMES - 75


def test_a_relabelled_episode_is_scored_on_its_labels_at_its_labelled_frames(setup: tuple[Dataset, Path]) -> None:
    from xbg.dataset.schema import RELABEL_AT_FIELD, relabel_target_field

    ds, ck = setup
    ep = ds.episode("ep0")
    arrays = {name: ep.load(name) for name in ("timestamp_s", "rgb", "depth_mm", "joint_pos_rad", "motor_current",
                                               "walk_goal", "behaviour_id", "segment")}  # fmt: skip
    at = np.arange(N_FRAMES) % 3 == 0
    labels = np.random.default_rng(1).standard_normal((N_FRAMES, 10, 24)).astype(np.float32)
    field = relabel_target_field(10, 24)
    with EpisodeWriter(ds.root, "relabelled", spec=ICUB_SIM, meta={"behaviour": "handwave", "relabel": {"stride": 3}},
                       extra_fields={RELABEL_AT_FIELD.name: RELABEL_AT_FIELD, field.name: field}) as w:  # fmt: skip
        w.append_many({**arrays, RELABEL_AT_FIELD.name: at, field.name: labels})
    runner = PolicyRunner.from_checkpoint(ck, spec=ICUB_SIM)
    pred, target = predict_episode(runner, Dataset(ds.root).episode("relabelled"))
    full_pred, _ = predict_episode(runner, ep)
    # Every third frame from 45 on has a full window, to the episode's end: no future frame needed.
    frames = np.arange(45, N_FRAMES, 3)
    assert np.array_equal(target, labels[frames, 9].astype(np.float64))
    assert np.allclose(pred[: len(full_pred[::3])], full_pred[::3])
