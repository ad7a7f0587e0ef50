"""Damped least-squares position IK on MuJoCo Jacobians, with a posture pull.

Used by the scripted human (to put its hands where a gesture needs them) and by the
teleoperator expert (to reach the human's hand). Works in place on an ``MjData`` whose other
joints are left as they are.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np


@dataclass(frozen=True, kw_only=True)
class IkConfig:
    iterations: int = 6
    damping: float = 1e-3  # added to J J^T, m^2
    posture_weight: float = 0.02  # pull towards ``q_pref`` in the null space, 1/rad^2
    max_step_rad: float = 0.25


@dataclass(frozen=True, kw_only=True)
class IkChain:
    """The joints an IK call may move: qpos and dof addresses (hinges only), limits in rad."""

    qpos_adr: np.ndarray
    dof_adr: np.ndarray
    lo_rad: np.ndarray
    hi_rad: np.ndarray
    stiffness: np.ndarray  # per-joint multiplier of the posture pull (1 = nominal)

    @staticmethod
    def from_joints(model: mujoco.MjModel, names: list[str], stiffness: dict[str, float] | None = None) -> IkChain:
        ids = [model.joint(n).id for n in names]
        ranges = model.jnt_range[ids]
        limited = model.jnt_limited[ids].astype(bool)
        lo = np.where(limited, ranges[:, 0], -np.pi)
        hi = np.where(limited, ranges[:, 1], np.pi)
        stiff = np.asarray([next((v for k, v in (stiffness or {}).items() if k in n), 1.0) for n in names])
        return IkChain(qpos_adr=model.jnt_qposadr[ids].copy(), dof_adr=model.jnt_dofadr[ids].copy(), lo_rad=lo,
                       hi_rad=hi, stiffness=stiff)  # fmt: skip


def solve_site_positions(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    site_ids: list[int],
    targets_xyz: np.ndarray,
    chain: IkChain,
    *,
    q_pref_rad: np.ndarray | None = None,
    config: IkConfig | None = None,
) -> float:
    """Move ``chain`` joints of ``data.qpos`` so each site approaches its target.

    Args:
        site_ids: K site ids.
        targets_xyz: (K, 3) world positions, metres.

    Returns the largest remaining position error in metres; ``data`` kinematics are updated.
    """
    cfg = config or IkConfig()
    targets = np.asarray(targets_xyz, np.float64).reshape(len(site_ids), 3)
    jacp = np.zeros((3, model.nv))
    n = len(chain.qpos_adr)
    for _ in range(cfg.iterations):
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        e = (targets - data.site_xpos[site_ids]).reshape(-1)
        jac = np.zeros((3 * len(site_ids), n))
        for k, site in enumerate(site_ids):
            mujoco.mj_jacSite(model, data, jacp, None, site)
            jac[3 * k : 3 * k + 3] = jacp[:, chain.dof_adr]
        q = data.qpos[chain.qpos_adr]
        # Minimise |J dq - e|^2 + damping |dq|^2 + w |q + dq - q_pref|^2.
        w = cfg.posture_weight * chain.stiffness
        h = jac.T @ jac + np.diag(cfg.damping + w)
        g = jac.T @ e
        if q_pref_rad is not None:
            g = g + w * (q_pref_rad - q)
        dq = np.clip(np.linalg.solve(h, g), -cfg.max_step_rad, cfg.max_step_rad)
        data.qpos[chain.qpos_adr] = np.clip(q + dq, chain.lo_rad, chain.hi_rad)
    mujoco.mj_kinematics(model, data)
    return float(np.max(np.linalg.norm(targets - data.site_xpos[site_ids], axis=1)))
