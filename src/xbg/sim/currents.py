"""Simulated arm motor currents: actuator torque -> current, 100 Hz samples, causal low-pass.

A joint torque tau needs a motor current I = tau / (k_t * gear). With ergoCub-like arm drives
(k_t ~ 0.05 N m/A, gear 100:1, so 1 N m ~ 0.2 A) plus sensor noise, sampled at 100 Hz and
filtered by the same ``CausalLowpass`` the ingestion applies, then reported at the 30 Hz frame
(the newest filtered sample), so the proprioceptive input means what it means on the robot.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from xbg.spec.current_filter import CausalLowpass


@dataclass(frozen=True, kw_only=True)
class CurrentConfig:
    amp_per_nm: float = 0.2
    noise_a: float = 0.02  # std of white noise per 100 Hz sample, ampere


class MotorCurrentModel:
    def __init__(self, n_channels: int, rng: np.random.Generator, config: CurrentConfig | None = None) -> None:
        self.config = config or CurrentConfig()
        self.rng = rng
        self.filter = CausalLowpass(n_channels)
        self.latest = np.zeros(n_channels)
        self.latest_raw = np.zeros(n_channels)

    def reset(self) -> None:
        self.filter.reset()
        self.latest[:] = 0.0
        self.latest_raw[:] = 0.0

    def sample(self, torque_nm: np.ndarray) -> np.ndarray:
        """One 100 Hz sample from (C,) torques in N m; returns the filtered (C,) current in A."""
        raw = self.config.amp_per_nm * np.asarray(torque_nm, np.float64)
        raw = raw + self.config.noise_a * self.rng.standard_normal(raw.shape)
        self.latest_raw = raw
        self.latest = self.filter.filter(raw[None])[0]
        return self.latest.copy()
