"""Synthetic robot-logger recordings with known analytic signals.

Used by the tests (round trips with exact expectations), by the ingestion benchmark and by
``make demo`` before any simulator data exists. The layout is the real one
(``blf_writer``): 43 logger joints at 100 Hz, currents on the same ticks, camera stamps at
~30 Hz with jitter, a 20 Hz walking goal that starts late, extra channels (FTs, IMU,
velocities, a ``walking`` vector collection) the ingester must ignore, ``log`` and
``#refs#`` groups.

Signals (t in s from the recording start):
- joint ``j`` of the 43: ``c_j + 0.2 * sin(2 pi f_j t + j)`` rad with ``f_j = 0.2 + 0.05 j`` Hz
  and ``c_j`` the centre of the ergoCub limits (0 for joints XBG does not use);
- current ``j``: ``2 + sin(2 pi 0.5 t + j) + noise``;
- walking goal: ``[0.5 sin(2 pi 0.1 t), 0.3, -0.2]`` from ``walk_start_s`` on;
- RGB frame ``k``: a colour ramp whose red channel encodes ``k`` (``k % 256``), green 64,
  blue 192, so colour order and frame alignment can be checked; depth frame ``k``:
  ``1000 + 10 * (k % 200)`` mm everywhere, except 0 (no data) in the top-left 8x8 corner.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from xbg.ingest import blf_layout as L
from xbg.ingest.blf_writer import BlfChannel, BlfRecording, write_blf_recording
from xbg.spec.robot import ERGOCUB


@dataclass(frozen=True, kw_only=True)
class SyntheticLogConfig:
    name: str = "robot_logger_device_2024_03_08_09_16_45"
    duration_s: float = 4.0
    start_time_s: float = 1_700_000_000.0
    state_hz: float = 100.0
    camera_hz: float = 30.0
    camera_jitter_s: float = 0.004
    walk_hz: float = 20.0
    walk_start_s: float = 1.0
    width_px: int = 640
    height_px: int = 480
    seed: int = 0


def joint_signal(t_rel: np.ndarray) -> np.ndarray:
    """(T, 43) analytic joint positions in rad at times ``t_rel`` (s from start)."""
    j = np.arange(len(L.LOGGER_JOINTS))
    lo, hi = ERGOCUB.limits_rad()
    centre = np.array([(lo + hi)[ERGOCUB.joint_names.index(n)] / 2 if n in ERGOCUB.joint_names else 0.0
                       for n in L.LOGGER_JOINTS])  # fmt: skip
    return centre[None] + 0.2 * np.sin(2 * np.pi * (0.2 + 0.05 * j)[None] * t_rel[:, None] + j[None])


def walk_signal(t_rel: np.ndarray) -> np.ndarray:
    """(T, 3) walking goal at ``t_rel``."""
    return np.stack([0.5 * np.sin(2 * np.pi * 0.1 * t_rel), np.full_like(t_rel, 0.3), np.full_like(t_rel, -0.2)], 1)


def rgb_frame(k: int, width: int, height: int) -> np.ndarray:
    img = np.empty((height, width, 3), np.uint8)
    img[..., 0] = k % 256
    img[..., 1] = 64
    img[..., 2] = 192
    return img


def depth_frame(k: int, width: int, height: int) -> np.ndarray:
    img = np.full((height, width), 1000 + 10 * (k % 200), np.uint16)
    img[:8, :8] = 0
    return img


def camera_times(cfg: SyntheticLogConfig) -> np.ndarray:
    """Absolute camera stamps: nominal 1/camera_hz grid plus bounded uniform jitter."""
    rng = np.random.default_rng(cfg.seed)
    n = int(cfg.duration_s * cfg.camera_hz)
    jitter = rng.uniform(-cfg.camera_jitter_s, cfg.camera_jitter_s, n)
    return cfg.start_time_s + 0.02 + np.arange(n) / cfg.camera_hz + jitter


def make_recording(cfg: SyntheticLogConfig) -> BlfRecording:
    rng = np.random.default_rng(cfg.seed + 1)
    t_state = cfg.start_time_s + np.arange(int(cfg.duration_s * cfg.state_hz)) / cfg.state_hz
    rel = t_state - cfg.start_time_s
    q = joint_signal(rel)
    j = np.arange(len(L.LOGGER_JOINTS))
    currents = 2 + np.sin(2 * np.pi * 0.5 * rel[:, None] + j[None]) + 0.05 * rng.standard_normal(q.shape)
    t_walk = cfg.start_time_s + np.arange(cfg.walk_start_s, cfg.duration_s, 1.0 / cfg.walk_hz)
    walk = walk_signal(t_walk - cfg.start_time_s)
    names = list(L.LOGGER_JOINTS)
    channels = [
        BlfChannel(path=L.JOINT_POSITIONS, timestamps_s=t_state, data=q, names=names, unit="rad"),
        BlfChannel(path="joints_state/velocities", timestamps_s=t_state, data=np.gradient(q, axis=0) * cfg.state_hz, names=names),
        BlfChannel(path=L.MOTOR_CURRENTS, timestamps_s=t_state, data=currents, names=names),
        BlfChannel(path="motors_state/PWM", timestamps_s=t_state, data=np.zeros_like(q), names=names),
        BlfChannel(path="FTs/l_arm_ft", timestamps_s=t_state, data=rng.standard_normal((len(t_state), 6)),
                   names=["f_x", "f_y", "f_z", "mu_x", "mu_y", "mu_z"]),
        BlfChannel(path="orientations/waist_imu_0", timestamps_s=t_state, data=np.zeros((len(t_state), 3)), names=["r", "p", "y"]),
        BlfChannel(path="walking/com/position", timestamps_s=t_walk, data=np.zeros((len(t_walk), 3)), names=["x", "y", "z"]),
        BlfChannel(path=L.WALK_GOAL, timestamps_s=t_walk, data=walk),  # default element_0..2 names
    ]  # fmt: skip
    w, h = cfg.width_px, cfg.height_px
    return BlfRecording(
        name=cfg.name,
        channels=channels,
        camera_timestamps_s=camera_times(cfg),
        rgb_frame=lambda k: rgb_frame(k, w, h),
        depth_frame=lambda k: depth_frame(k, w, h),
        log_messages=["[INFO] synthetic recording", "[INFO] xbg test fixture"],
    )


def write_synthetic_log(root: Path, cfg: SyntheticLogConfig | None = None) -> Path:
    """Write one synthetic recording under ``root``; returns its directory."""
    return write_blf_recording(root, make_recording(cfg or SyntheticLogConfig()))
