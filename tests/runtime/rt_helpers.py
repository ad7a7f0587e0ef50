"""Tiny generated inputs for the runtime tests: a small real XBGNet, stats, observations."""

from __future__ import annotations

import numpy as np
import torch

from xbg.dataset.stats import NormStats
from xbg.model.config import model_preset
from xbg.model.xbg_net import XBGNet
from xbg.spec.control import Observation
from xbg.spec.robot import ICUB_SIM, RobotSpec

SPEC = ICUB_SIM
TINY_IMAGE = 32


def tiny_model(seed: int = 0, variant: str = "rgbd", behaviour_classes: int = 0) -> XBGNet:
    """A real XBGNet at 32 px (1x1 maps), width 16: fast on CPU, every branch exercised."""
    torch.manual_seed(seed)
    config = model_preset("small", variant=variant, image_size=TINY_IMAGE, hidden=16, depth_channels=(4, 4, 4, 4, 4, 4, 8),
                          behaviour_classes=behaviour_classes)  # fmt: skip
    return XBGNet(config).eval()


def tiny_stats(spec: RobotSpec = SPEC) -> NormStats:
    n = spec.state_dim
    lo, hi = spec.limits_rad()
    mean = np.zeros(n)
    mean[spec.n_currents : spec.n_currents + spec.n_joints] = (lo + hi) / 2
    std = np.linspace(0.3, 1.5, n)
    return NormStats(names=spec.state_names, mean=mean, std=std, n_frames=100, episodes=("ep0",))


def home_rad(spec: RobotSpec = SPEC) -> np.ndarray:
    lo, hi = spec.limits_rad()
    return (lo + hi) / 2


def observation(
    t_s: float,
    *,
    spec: RobotSpec = SPEC,
    q_rad: np.ndarray | None = None,
    size: tuple[int, int] = (48, 64),
    seed: int | None = None,
    camera_stamp_s: float | None = None,
    depth_stamp_s: float | None = None,
    joint_stamp_s: float | None = None,
    camera_ok: bool = True,
    joint_ok: bool = True,
) -> Observation:
    """A plausible observation stamped ``t_s`` (each stamp overridable)."""
    rng = np.random.default_rng(int(t_s * 1000) if seed is None else seed)
    h, w = size
    cam = t_s if camera_stamp_s is None else camera_stamp_s
    return Observation(
        rgb=rng.integers(1, 255, (h, w, 3), dtype=np.uint8),
        depth_mm=rng.integers(300, 6000, (h, w), dtype=np.uint16),
        camera_stamp_s=cam,
        depth_stamp_s=cam if depth_stamp_s is None else depth_stamp_s,
        joint_pos_rad=home_rad(spec) if q_rad is None else np.asarray(q_rad, np.float64),
        motor_current=rng.normal(0, 0.1, spec.n_currents),
        joint_stamp_s=t_s if joint_stamp_s is None else joint_stamp_s,
        camera_ok=camera_ok,
        joint_ok=joint_ok,
    )
