"""An untrained, tiny checkpoint for the iCub simulator spec (32 px, width 16)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from xbg.dataset.stats import NormStats
from xbg.model.checkpoint import save_checkpoint
from xbg.model.config import ModelConfig
from xbg.model.xbg_net import XBGNet
from xbg.spec.robot import ICUB_SIM


def tiny_checkpoint(path: Path, *, variant: str = "rgbd", rest_rad: np.ndarray | None = None,
                    behaviour_classes: int = 0, seed: int = 0, depth_models: list[str] | None = None) -> Path:
    """Stats centred on ``rest_rad`` (default zeros) with a small std, so outputs move;
    ``seed``: the random initial weights; ``depth_models``: recorded as training records its
    demonstrations' depth models (None: not recorded, as before the record)."""
    torch.manual_seed(seed)
    model = XBGNet(ModelConfig(variant=variant, preset="custom", image_size=32, hidden=16,  # type: ignore[arg-type]
                               depth_channels=(4, 4, 4, 4, 4, 4, 8), behaviour_classes=behaviour_classes))  # fmt: skip
    joints = np.zeros(ICUB_SIM.n_joints) if rest_rad is None else rest_rad
    mean = np.concatenate([np.zeros(ICUB_SIM.n_currents), joints, np.zeros(ICUB_SIM.n_walk)])
    stats = NormStats(names=ICUB_SIM.state_names, mean=mean, std=np.full(ICUB_SIM.state_dim, 0.01), n_frames=1,
                      episodes=("none",))  # fmt: skip
    return save_checkpoint(path, model, stats=stats, spec=ICUB_SIM, epoch=0, train_episodes=[], val_episodes=[],
                           summary={} if depth_models is None else {"depth_models": depth_models})
