"""The simulator's depth models by name (``xbg.sim.depth_model`` implements them), here so that
configs can name their default without importing the simulator."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

DEPTH_MODELS: tuple[str, ...] = ("exact", "realsense")
"""``exact``: the renderer's depth; ``realsense``: what ergoCub's RealSense D450 makes of it."""

DEFAULT_DEPTH_MODEL = "realsense"
"""What generation and the demo render unless told otherwise: the robot's sensor. Evaluation,
relabelling and simulated runs render what the network was trained on (its checkpoint says)."""


def episode_depth_model(meta: Mapping[str, Any]) -> str | None:
    """The depth model an episode's ``meta.json`` records under ``simulator``: exact for a
    simulated episode from before the record, None for a real-robot one (the sensor's depth)."""
    simulator = meta.get("simulator")
    return str(simulator.get("depth_model", "exact")) if simulator else None
