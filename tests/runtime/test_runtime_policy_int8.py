"""A policy whose depth CNNs run in int8: calibrated on a dataset's frames, written and read
back as the same policy with the same outputs, near the fp32 policy's; malformed or
contradictory settings are refused."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from rt_helpers import SPEC, TINY_IMAGE, tiny_model, tiny_stats
from test_runtime_runner import _frames
from xbg.dataset.writer import EpisodeWriter, create_dataset
from xbg.model.checkpoint import save_checkpoint
from xbg.runtime.policy_int8 import depth_frames, with_depth_int8
from xbg.runtime.policy_spec import PolicySpec, build_runner, load_policy
from xbg.runtime.runner import RunnerConfig, compute_path
from xbg.spec.errors import CheckpointError, DataError

N_FRAMES = 40


def _checkpoint(path: Path, seed: int = 0) -> Path:
    return save_checkpoint(path, tiny_model(seed=seed, variant="depth"), stats=tiny_stats(), spec=SPEC, epoch=0,
                           train_episodes=["a"], val_episodes=["b"], summary={})  # fmt: skip


def _dataset(root: Path) -> Path:
    create_dataset(root, SPEC, image_size=TINY_IMAGE)
    rng = np.random.default_rng(0)
    yy = np.linspace(800, 3500, TINY_IMAGE)[None, :, None]
    for e in range(2):
        with EpisodeWriter(root, f"ep{e}", spec=SPEC, meta={"behaviour": "idle"}) as w:
            w.append_many({
                "timestamp_s": np.arange(N_FRAMES) / 30.0,
                "rgb": rng.integers(0, 255, (N_FRAMES, TINY_IMAGE, TINY_IMAGE, 3), dtype=np.uint8),
                "depth_mm": (yy + rng.normal(0, 40, (N_FRAMES, TINY_IMAGE, TINY_IMAGE))).astype(np.uint16),
                "joint_pos_rad": (0.1 * rng.standard_normal((N_FRAMES, SPEC.n_joints))).astype(np.float32),
                "motor_current": rng.standard_normal((N_FRAMES, SPEC.n_currents)).astype(np.float32),
                "walk_goal": np.zeros((N_FRAMES, SPEC.n_walk), np.float32),
                "behaviour_id": np.zeros(N_FRAMES, np.int16),
                "segment": np.zeros(N_FRAMES, np.int32),
            })  # fmt: skip
    return root


@pytest.fixture
def int8_policy(tmp_path: Path) -> tuple[PolicySpec, PolicySpec, dict]:
    fp32 = PolicySpec(checkpoint=_checkpoint(tmp_path / "run" / "epoch_0"),
                      walking_checkpoint=_checkpoint(tmp_path / "run_walking" / "epoch_0", seed=1), walk_start_agree=0.2,
                      schedule="now")  # fmt: skip
    int8, errors = with_depth_int8(fp32, _dataset(tmp_path / "ds"), frames=16)
    return fp32, int8, errors


def test_an_int8_policy_reads_back_as_itself_and_stays_near_the_fp32_policy(tmp_path: Path, int8_policy: tuple) -> None:
    fp32, int8, errors = int8_policy
    joints, walking = int8.depth_int8
    assert walking is not None and joints != walking  # each network its own ranges
    for error in errors.values():
        assert 0 < error["rms_rel"] < 0.1
    sha = int8.write(tmp_path / "policy.json")
    loaded = load_policy(tmp_path / "policy.json")
    assert loaded.spec == int8 and loaded.sha256 == sha
    a, b, reference = build_runner(int8), build_runner(loaded.spec), build_runner(fp32)
    assert "int8 depth CNN" in compute_path(a.joints.config) and "int8" not in compute_path(reference.joints.config)
    pairs = [(a.push(f), b.push(f), reference.push(f)) for f in _frames(60)]
    compared = [(x, y, z) for x, y, z in pairs if x is not None]
    assert compared
    for x, y, z in compared:
        assert np.array_equal(x, y)  # the robot runs what was evaluated
        assert np.abs(x - z).max() < 0.05 and not np.array_equal(x, z)


def test_an_fp32_policy_file_has_no_int8_field(tmp_path: Path, int8_policy: tuple) -> None:
    fp32, _, _ = int8_policy
    fp32.write(tmp_path / "policy.json")
    assert "depth_int8" not in json.loads((tmp_path / "policy.json").read_text())


def test_calibration_frames_are_the_runners_depth_input(tmp_path: Path) -> None:
    frames = depth_frames(_dataset(tmp_path / "ds"), count=10, image_size=TINY_IMAGE, clamp_mm=4000.0)
    assert frames.shape == (10, 1, TINY_IMAGE, TINY_IMAGE) and 0.15 < float(frames.min()) and float(frames.max()) < 0.95
    with pytest.raises(DataError, match="80 frames, calibrating the int8 depth CNN asks 81"):
        depth_frames(tmp_path / "ds", count=81, image_size=TINY_IMAGE, clamp_mm=4000.0)


@pytest.mark.parametrize(("edit", "message"), [
    (lambda o: {**o, "depth_int8": [[0, 1]]}, "depth_int8 must be"),
    (lambda o: {**o, "depth_int8": {**o["depth_int8"], "checkpoint": [[0, 1, 2]]}}, r"depth_int8.checkpoint must be a list"),
    (lambda o: {**o, "depth_int8": {**o["depth_int8"], "walking_checkpoint": None}}, "walking checkpoint's ranges"),
    (lambda o: {**o, "bf16": True}, "exclude each other"),
])  # fmt: skip
def test_malformed_int8_settings_are_refused_naming_the_file(tmp_path: Path, int8_policy: tuple, edit: object,
                                                              message: str) -> None:  # fmt: skip
    int8_policy[1].write(tmp_path / "policy.json")
    obj = json.loads((tmp_path / "policy.json").read_text())
    (tmp_path / "bad.json").write_text(json.dumps(edit(obj)))  # type: ignore[operator]
    with pytest.raises(CheckpointError, match=message) as info:
        load_policy(tmp_path / "bad.json")
    assert str(tmp_path / "bad.json") in str(info.value)


def test_the_int8_depth_cnn_runs_on_the_cpu_in_fp32_only() -> None:
    with pytest.raises(ValueError, match="CPU only"):
        RunnerConfig(depth_int8=((0.0, 1.0),), bf16=True)
    with pytest.raises(ValueError, match="CPU only"):
        RunnerConfig(depth_int8=((0.0, 1.0),), device="cuda")
