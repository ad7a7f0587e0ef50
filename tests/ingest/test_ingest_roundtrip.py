"""Round trips with known analytic signals through the real BLF layout."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest
from scipy import signal

from xbg.dataset import Dataset
from xbg.ingest import blf_layout as L
from xbg.ingest.blf_reader import open_recording
from xbg.ingest.convert import IngestConfig
from xbg.ingest.ingest import ingest
from xbg.ingest.records import RecordSelection
from xbg.ingest.synthetic import SyntheticLogConfig, camera_times, joint_signal, walk_signal
from xbg.ingest.sync import SyncConfig
from xbg.spec import ERGOCUB
from xbg.spec.current_filter import CurrentFilterConfig

XBG_COLS = [L.LOGGER_JOINTS.index(n) for n in ERGOCUB.joint_names]
CUR_COLS = [L.LOGGER_JOINTS.index(n) for n in ERGOCUB.current_joints]


def _ingest(log_dir: Path, out: Path, **sync: object) -> Dataset:
    result = ingest(log_dir.parent, out, spec=ERGOCUB, image_size=64, config=IngestConfig(sync=SyncConfig(**sync)))
    assert result.ok, result.rejected
    return Dataset(out)


def test_reader_parses_the_logger_hierarchy(small_log) -> None:
    rec = open_recording(small_log())
    assert {L.JOINT_POSITIONS, L.MOTOR_CURRENTS, L.CAMERA_RGB, L.CAMERA_DEPTH, L.WALK_GOAL} <= set(rec.channels)
    assert rec.channel(L.JOINT_POSITIONS).names == L.LOGGER_JOINTS
    assert rec.channel(L.WALK_GOAL).names == ("element_0", "element_1", "element_2")
    assert "walking/com/position" in rec.channels and "FTs/l_arm_ft" in rec.channels  # present, ignored
    assert not any(p.startswith("log") for p in rec.channels)  # text log group skipped


def test_state_is_interpolated_onto_the_camera_clock(small_log, tmp_path: Path) -> None:
    cfg = SyntheticLogConfig(width_px=160, height_px=120, duration_s=3.0)
    ep = _ingest(small_log(), tmp_path / "ds").episodes[0]
    cam = camera_times(cfg)
    t = ep.load("timestamp_s")
    np.testing.assert_array_equal(t, cam)  # every frame kept, on the camera clock
    expected = joint_signal(t - cfg.start_time_s)[:, XBG_COLS]
    err = np.abs(ep.load("joint_pos_rad") - expected).max()
    # Linear interpolation of 0.2 sin(2 pi f t), f <= 2.3 Hz, at 100 Hz: error <= A w^2 h^2 / 8.
    bound = 0.2 * (2 * np.pi * 2.3) ** 2 * 0.01**2 / 8 + 1e-6  # + float32 storage
    assert err <= bound, (err, bound)
    report = ep.meta["sync_report"]
    assert report["state_skew_ms"]["max"] <= 5.0 + 1e-6  # half a 100 Hz period at most
    assert abs(report["camera_rate_hz"] - 30.0) < 0.2


def test_latest_sample_mode_is_zero_order_hold(small_log, tmp_path: Path) -> None:
    rec_dir = small_log()
    ep = _ingest(rec_dir, tmp_path / "ds", state_sampling="latest").episodes[0]
    with h5py.File(rec_dir / f"{rec_dir.name}.mat") as f:
        ts = f[f"{L.ROOT_GROUP}/{L.JOINT_POSITIONS}/timestamps"][:, 0]
        q = f[f"{L.ROOT_GROUP}/{L.JOINT_POSITIONS}/data"][:, 0, :][:, XBG_COLS]
    t = ep.load("timestamp_s")
    idx = np.searchsorted(ts, t, side="right") - 1
    np.testing.assert_allclose(ep.load("joint_pos_rad"), q[idx], atol=1e-6)
    assert ep.meta["sync_report"]["state_skew_ms"]["max"] < 10.0


def test_currents_equal_sosfilt_at_100hz_before_sampling(small_log, tmp_path: Path) -> None:
    rec_dir = small_log()
    ep = _ingest(rec_dir, tmp_path / "ds").episodes[0]
    with h5py.File(rec_dir / f"{rec_dir.name}.mat") as f:
        ts = f[f"{L.ROOT_GROUP}/{L.MOTOR_CURRENTS}/timestamps"][:, 0]
        raw = f[f"{L.ROOT_GROUP}/{L.MOTOR_CURRENTS}/data"][:, 0, :][:, CUR_COLS]
    filtered = signal.sosfilt(CurrentFilterConfig().sos(), raw, axis=0)
    t = ep.load("timestamp_s")
    expected = np.stack([np.interp(t, ts, filtered[:, j]) for j in range(8)], axis=1)
    np.testing.assert_allclose(ep.load("motor_current"), expected, atol=2e-6)


def test_colour_order_frame_alignment_and_depth_units(small_log, tmp_path: Path) -> None:
    ep = _ingest(small_log(), tmp_path / "ds").episodes[0]
    rgb = ep.load("rgb")
    depth = ep.load("depth_mm")
    k = np.arange(ep.n_frames)
    # Red encodes the PNG number; img_0 belongs to the first timestamp (no one-frame shift).
    np.testing.assert_array_equal(rgb[:, 32, 32, 0], k % 256)
    assert np.all(rgb[:, 32, 32, 1] == 64) and np.all(rgb[:, 32, 32, 2] == 192)  # not BGR
    np.testing.assert_array_equal(depth[:, 32, 32], 1000 + 10 * (k % 200))  # millimetres
    assert rgb.shape[1:] == (64, 64, 3) and depth.dtype == np.uint16


@pytest.mark.parametrize("mode", ["zero", "drop"])
def test_walking_goal_held_and_start_handled(small_log, tmp_path: Path, mode: str) -> None:
    cfg = SyntheticLogConfig(width_px=160, height_px=120, duration_s=3.0)
    ep = _ingest(small_log(), tmp_path / "ds", walk_before_first=mode).episodes[0]
    t = ep.load("timestamp_s") - cfg.start_time_s
    w = ep.load("walk_goal")
    before = t < cfg.walk_start_s
    if mode == "zero":
        assert before.sum() > 20 and np.all(w[before] == 0.0)
    else:
        assert not before.any()
        assert ep.meta["sync_report"]["frames_dropped_before_first_walk_goal"] > 20
    t_walk = np.arange(cfg.walk_start_s, cfg.duration_s, 1 / cfg.walk_hz)
    after = ~before
    held = walk_signal(t_walk[np.searchsorted(t_walk, t[after], side="right") - 1])
    np.testing.assert_allclose(w[after], held, atol=1e-6)


def test_record_selection_in_seconds(small_log, tmp_path: Path) -> None:
    rec_dir = small_log()
    sel = RecordSelection.parse(f"{rec_dir.name}@1@2:handshake")
    result = ingest(rec_dir.parent, tmp_path / "ds", spec=ERGOCUB, selections=[sel], image_size=32)
    assert result.ok
    ep = Dataset(tmp_path / "ds").episode(f"{rec_dir.name}@1@2")
    t = ep.load("timestamp_s")
    t0 = camera_times(SyntheticLogConfig())[0]
    assert t[0] - t0 >= 1.0 and t[-1] - t0 <= 2.0 and 28 <= ep.n_frames <= 31
    assert ep.meta["behaviour"] == "handshake" and set(ep.load("behaviour_id")) == {1}
    assert ep.meta["source"]["mat_sha256"] and len(ep.meta["source"]["mat_sha256"]) == 64
