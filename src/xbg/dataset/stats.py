"""Z-score statistics of the state vector, computed over the training episodes only.

The state per frame is ``[motor_current (8), joint_pos_rad (21), walk_goal (3)]`` and the
target is its last 24 values, so one set of statistics serves both. Stored as JSON with the
feature names, so a checkpoint built for another layout is refused rather than misread.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from xbg.dataset.atomic import write_json_atomic
from xbg.dataset.reader import Episode
from xbg.spec.errors import DataError
from xbg.spec.robot import RobotSpec

STATE_FIELDS = ("motor_current", "joint_pos_rad", "walk_goal")
MIN_STD = 1e-6
# Smallest std a predicted quantity is scaled by. Every target weighs the same in the
# z-scored loss, so a joint that barely moves (torso, eyes, the idle wrist: 0.0002 rad std
# in the simulated demonstrations) would otherwise turn its servo jitter into the largest
# errors of all; below these it is noise, not behaviour.
STD_FLOOR = {"joint_pos/": 0.01, "walk/": 0.05}  # rad; fraction of full scale


@dataclass(frozen=True, kw_only=True)
class NormStats:
    """Per-feature mean and std of the state vector (float64, shape (state_dim,)).

    A feature whose std is below ``MIN_STD`` (e.g. a walking axis never used) gets std 1, so
    it is centred but not blown up; ``constant`` lists those features. Joint positions and
    walking values are scaled by at least their ``STD_FLOOR``.
    """

    names: tuple[str, ...]
    mean: np.ndarray
    std: np.ndarray
    n_frames: int
    episodes: tuple[str, ...]
    constant: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        n = len(self.names)
        if self.mean.shape != (n,) or self.std.shape != (n,):
            raise DataError(f"stats: mean/std shapes {self.mean.shape}/{self.std.shape}, expected ({n},)")
        if not (np.isfinite(self.mean).all() and np.isfinite(self.std).all() and (self.std > MIN_STD).all()):
            raise DataError("stats: mean/std must be finite and every std > 1e-6")

    def state(self, x: np.ndarray) -> np.ndarray:
        """Z-score a (..., state_dim) state array."""
        return ((x - self.mean) / self.std).astype(np.float32)

    def state_part(self, x: np.ndarray, part: slice) -> np.ndarray:
        """Z-score a (..., n) array of the features ``part`` of the state (e.g. the targets)."""
        return ((x - self.mean[part]) / self.std[part]).astype(np.float32)

    def target_slice(self, spec: RobotSpec) -> slice:
        return slice(spec.n_currents, spec.state_dim)

    def check_names(self, expected: Iterable[str], *, source: str) -> None:
        if tuple(expected) != self.names:
            raise DataError(f"normaliser feature names do not match: expected {tuple(expected)}, got {self.names}", source=source)

    def to_json(self) -> dict[str, Any]:
        return {
            "names": list(self.names),
            "mean": self.mean.tolist(),
            "std": self.std.tolist(),
            "n_frames": self.n_frames,
            "episodes": list(self.episodes),
            "constant": list(self.constant),
        }

    @classmethod
    def from_json(cls, obj: dict[str, Any]) -> NormStats:
        try:
            return cls(
                names=tuple(obj["names"]),
                mean=np.asarray(obj["mean"], np.float64),
                std=np.asarray(obj["std"], np.float64),
                n_frames=int(obj["n_frames"]),
                episodes=tuple(obj["episodes"]),
                constant=tuple(obj.get("constant", ())),
            )
        except KeyError as exc:
            raise DataError(f"stats: missing key {exc.args[0]!r}") from None

    def digest(self) -> str:
        return hashlib.sha256(json.dumps(self.to_json(), sort_keys=True).encode()).hexdigest()

    def save(self, path: Path) -> None:
        write_json_atomic(Path(path), self.to_json())

    @classmethod
    def load(cls, path: Path) -> NormStats:
        return cls.from_json(json.loads(Path(path).read_text()))


def state_array(episode: Episode) -> np.ndarray:
    """The episode's raw state vectors, shape (T, state_dim), float64. A non-finite value (the
    writer refuses them, so the file was changed since) is an error naming its frame and field."""
    parts = []
    for name in STATE_FIELDS:
        values = episode.load(name).astype(np.float64)
        bad = ~np.isfinite(values.reshape(len(values), -1)).all(axis=1)
        if bad.any():
            raise DataError("non-finite value", source=str(episode.path), frame=int(np.argmax(bad)), field=name)
        parts.append(values)
    return np.concatenate(parts, axis=1)


def compute_stats(episodes: Iterable[Episode], spec: RobotSpec) -> NormStats:
    """Mean and unbiased std over every frame of ``episodes`` (streamed, one episode at a time)."""
    total = np.zeros(spec.state_dim)
    total_sq = np.zeros(spec.state_dim)
    n = 0
    ids = []
    for ep in episodes:
        x = state_array(ep)
        # Shift by the first episode's mean for numerical stability of the sum of squares.
        if n == 0:
            shift = x.mean(axis=0)
        d = x - shift
        total += d.sum(axis=0)
        total_sq += (d * d).sum(axis=0)
        n += len(x)
        ids.append(ep.episode_id)
    if n < 2:
        raise DataError(f"need at least 2 frames to compute statistics, got {n}")
    mean_d = total / n
    var = np.maximum(total_sq - n * mean_d**2, 0.0) / (n - 1)
    std = np.sqrt(var)
    names = spec.state_names
    constant = tuple(name for name, s in zip(names, std, strict=True) if s <= MIN_STD)
    std = np.where(std <= MIN_STD, 1.0, std)
    floor = np.array([next((f for prefix, f in STD_FLOOR.items() if name.startswith(prefix)), 0.0) for name in names])
    std = np.maximum(std, floor)
    return NormStats(names=names, mean=mean_d + shift, std=std, n_frames=n, episodes=tuple(ids), constant=constant)
