"""Offline metrics for real data, where no simulator can score a closed loop.

Inputs are per-frame predictions and targets of one held-out episode in physical units:
arrays (N, Y) with Y = 24 ordered like ``RobotSpec.target_names`` (21 joint positions in
rad, then the 3 walking values in [-1, 1]). Pure numpy.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from xbg.spec.limits import WALK_DEADBAND
from xbg.spec.robot import RobotSpec


@dataclass(frozen=True, kw_only=True)
class OnsetConfig:
    """When a motion "starts": arm joints leave the first frame's pose by ``arm_threshold_rad``
    (max over joints) or a walking value exceeds ``walk_threshold``."""

    arm_threshold_rad: float = 0.15
    walk_threshold: float = WALK_DEADBAND


def target_groups(spec: RobotSpec) -> dict[str, np.ndarray]:
    """Indices into the 24-dim target of the groups reported apart: ``arms``, ``head_torso``, ``walk``."""
    arms = [i for i, j in enumerate(spec.joint_names) if j.startswith(("l_", "r_"))]
    head_torso = [i for i, j in enumerate(spec.joint_names) if not j.startswith(("l_", "r_"))]
    walk = list(range(spec.n_joints, spec.n_joints + spec.n_walk))
    return {"arms": np.asarray(arms), "head_torso": np.asarray(head_torso), "walk": np.asarray(walk)}


def _check(pred: np.ndarray, target: np.ndarray, spec: RobotSpec) -> tuple[np.ndarray, np.ndarray]:
    pred, target = np.asarray(pred, np.float64), np.asarray(target, np.float64)
    if pred.shape != target.shape or pred.ndim != 2 or pred.shape[1] != spec.target_dim:
        raise ValueError(f"expected predictions and targets of shape (N, {spec.target_dim}), got {pred.shape} and {target.shape}")
    return pred, target


def group_errors(pred: np.ndarray, target: np.ndarray, spec: RobotSpec) -> dict[str, dict[str, float]]:
    """Open-loop error per group: ``{"mae", "rmse", "max"}`` over frames and the group's dims
    (rad for joint groups, fraction of full scale for ``walk``)."""
    pred, target = _check(pred, target, spec)
    out = {}
    for name, idx in target_groups(spec).items():
        err = pred[:, idx] - target[:, idx]
        out[name] = {
            "mae": float(np.mean(np.abs(err))),
            "rmse": float(np.sqrt(np.mean(err**2))),
            "max": float(np.max(np.abs(err))),
        }
    return out


def walk_agreement(pred_walk: np.ndarray, target_walk: np.ndarray, *, deadband: float = WALK_DEADBAND) -> dict[str, Any]:
    """Walking-command error and sign agreement, per walking value (forward, yaw_rate, lateral).

    Values are passed through the dead-band first (|v| < ``deadband`` -> 0), as the robot
    does, so the sign has three states (-1, 0, +1); ``sign_agreement`` is the fraction of
    frames whose three-state sign matches, ``moving_sign_agreement`` the same over frames
    where the target moves (``None`` if it never does).
    """
    p = np.where(np.abs(pred_walk) < deadband, 0.0, np.asarray(pred_walk, np.float64))
    t = np.where(np.abs(target_walk) < deadband, 0.0, np.asarray(target_walk, np.float64))
    same = np.sign(p) == np.sign(t)
    moving = t != 0
    moving_agree = [float(same[moving[:, k], k].mean()) if moving[:, k].any() else None for k in range(t.shape[1])]
    return {
        "mae": np.mean(np.abs(np.asarray(pred_walk) - np.asarray(target_walk)), axis=0).tolist(),
        "sign_agreement": same.mean(axis=0).tolist(),
        "moving_sign_agreement": moving_agree,
    }


def onset_frame(values: np.ndarray, spec: RobotSpec, config: OnsetConfig = OnsetConfig()) -> int | None:
    """First frame at which a motion starts in ``values`` (N, 24), ``None`` if none does."""
    groups = target_groups(spec)
    arms = values[:, groups["arms"]]
    arm_moved = np.max(np.abs(arms - arms[0]), axis=1) > config.arm_threshold_rad
    walked = np.max(np.abs(values[:, groups["walk"]]), axis=1) > config.walk_threshold
    hits = np.flatnonzero(arm_moved | walked)
    return int(hits[0]) if hits.size else None


def onset_delay_s(
    pred: np.ndarray, target: np.ndarray, spec: RobotSpec, *, dt_s: float, config: OnsetConfig = OnsetConfig()
) -> float | None:
    """Predicted onset minus demonstrated onset, in seconds (positive = the policy is late).

    ``None`` when the demonstration has no onset or the prediction never starts.
    """
    pred, target = _check(pred, target, spec)
    t_on, p_on = onset_frame(target, spec, config), onset_frame(pred, spec, config)
    if t_on is None or p_on is None:
        return None
    return (p_on - t_on) * dt_s


def episode_metrics(pred: np.ndarray, target: np.ndarray, spec: RobotSpec, *, dt_s: float) -> dict[str, Any]:
    """All offline metrics of one episode."""
    pred, target = _check(pred, target, spec)
    walk = target_groups(spec)["walk"]
    return {
        "frames": int(pred.shape[0]),
        "groups": group_errors(pred, target, spec),
        "walk": walk_agreement(pred[:, walk], target[:, walk]),
        "onset_delay_s": onset_delay_s(pred, target, spec, dt_s=dt_s),
    }


def aggregate(per_episode: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Frame-weighted mean of group MAE/RMSE over episodes and the onset delays' summary."""
    frames = np.asarray([m["frames"] for m in per_episode], np.float64)
    out: dict[str, Any] = {"episodes": len(per_episode), "frames": int(frames.sum()), "groups": {}}
    for group in per_episode[0]["groups"]:
        mae = np.asarray([m["groups"][group]["mae"] for m in per_episode])
        mse = np.asarray([m["groups"][group]["rmse"] ** 2 for m in per_episode])
        out["groups"][group] = {
            "mae": float(np.sum(mae * frames) / frames.sum()),
            "rmse": float(np.sqrt(np.sum(mse * frames) / frames.sum())),
        }
    delays = [m["onset_delay_s"] for m in per_episode if m["onset_delay_s"] is not None]
    out["onset_delay_s"] = {
        "n": len(delays),
        "missing": len(per_episode) - len(delays),
        "mean": float(np.mean(delays)) if delays else None,
        "median": float(np.median(delays)) if delays else None,
    }
    return out
