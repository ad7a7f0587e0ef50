"""Minimum-jerk interpolation, the profile of human reaching and of the operator's arm moves."""

from __future__ import annotations

import numpy as np


def min_jerk(phase: float) -> float:
    """Normalised minimum-jerk position for ``phase`` in [0, 1] (clamped): 10 s^3 - 15 s^4 + 6 s^5."""
    s = min(max(float(phase), 0.0), 1.0)
    return s * s * s * (10.0 + s * (-15.0 + 6.0 * s))


def blend(a: np.ndarray, b: np.ndarray, t_s: float, start_s: float, duration_s: float) -> np.ndarray:
    """``a`` before ``start_s``, ``b`` after ``start_s + duration_s``, minimum jerk between."""
    w = min_jerk((t_s - start_s) / duration_s) if duration_s > 0 else float(t_s >= start_s)
    return np.asarray(a) + w * (np.asarray(b) - np.asarray(a))
