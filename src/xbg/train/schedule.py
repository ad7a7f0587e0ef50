"""Learning-rate schedules: pure functions of the optimiser step, so a resumed run needs no state."""

from __future__ import annotations

import math

SCHEDULES = ("constant", "cosine")


def scheduled_lr(base_lr: float, *, schedule: str, step: int, total_steps: int) -> float:
    """The learning rate for optimiser step ``step`` (0-based) of ``total_steps``.

    "constant" is the paper's (Adam at a fixed rate). "cosine" anneals from ``base_lr`` at
    step 0 to 0 at ``total_steps`` (half a cosine), so the last checkpoint is not a noisy
    iterate of a fixed-rate walk; steps past the end stay at 0.
    """
    if schedule == "constant":
        return base_lr
    if schedule == "cosine":
        progress = min(step / max(total_steps, 1), 1.0)
        return base_lr * 0.5 * (1.0 + math.cos(math.pi * progress))
    raise ValueError(f"unknown lr schedule {schedule!r}; known: {SCHEDULES}")
