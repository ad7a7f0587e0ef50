"""The causal low-pass applied to arm motor currents, as in the authors' pipeline.

A 2nd-order Butterworth, 3 Hz cut-off at the 100 Hz state rate, run causally with the
filter state carried across the whole recording. Ingestion, the simulator and the runtime
all use this one class, so the proprioceptive input means the same thing everywhere.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import signal


@dataclass(frozen=True, kw_only=True)
class CurrentFilterConfig:
    order: int = 2
    cutoff_hz: float = 3.0
    sample_rate_hz: float = 100.0

    def sos(self) -> np.ndarray:
        """Second-order sections, shape (order // 2, 6)."""
        return np.asarray(
            signal.butter(self.order, self.cutoff_hz, btype="low", fs=self.sample_rate_hz, output="sos")
        )


class CausalLowpass:
    """Streaming multi-channel SOS filter with zero initial state.

    ``filter(x)`` with ``x`` of shape (T, C) returns the filtered (T, C) float64 samples and
    keeps the state, so filtering a recording in pieces equals filtering it at once.
    """

    def __init__(self, n_channels: int, config: CurrentFilterConfig | None = None) -> None:
        self.config = config or CurrentFilterConfig()
        self._sos = self.config.sos()
        self._zi = np.zeros((self._sos.shape[0], 2, n_channels))

    def filter(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, np.float64)
        if x.ndim != 2 or x.shape[1] != self._zi.shape[2]:
            raise ValueError(f"expected samples of shape (T, {self._zi.shape[2]}), got {x.shape}")
        y, self._zi = signal.sosfilt(self._sos, x, axis=0, zi=self._zi)
        return np.asarray(y)

    def reset(self) -> None:
        self._zi[:] = 0.0
