"""Behaviour labels (ids are stable: datasets store ``behaviour_id`` per frame) and the wave's shape."""

from __future__ import annotations

from dataclasses import dataclass

BEHAVIOURS: tuple[str, ...] = (
    "handwave",
    "handshake",
    "payload_reception",
    "walk",
    "walk_with_payload",
    "idle",
    "passerby",
)
"""The five interactive behaviours of the paper, then two non-interactive scenes."""

INTERACTIVE: tuple[str, ...] = BEHAVIOURS[:5]
PAYLOAD_BEHAVIOURS: tuple[str, ...] = ("payload_reception", "walk_with_payload")
"""The behaviours in which the robot holds the box."""
UNKNOWN_ID = -1


def behaviour_id(name: str | None) -> int:
    """Stable id of ``name``; ``None`` or ``"unknown"`` -> -1."""
    if name is None or name == "unknown":
        return UNKNOWN_ID
    try:
        return BEHAVIOURS.index(name)
    except ValueError:
        raise ValueError(f"unknown behaviour {name!r}; known: {', '.join(BEHAVIOURS)}") from None


SCENE_TYPES: tuple[str, ...] = (*BEHAVIOURS, "sequence")
"""What a simulated scene can be: one behaviour's, or "sequence" (several chained)."""


def behaviour_name(index: int) -> str:
    return "unknown" if index == UNKNOWN_ID else BEHAVIOURS[index]


@dataclass(frozen=True, kw_only=True)
class WaveShape:
    """The hand wave of the scripted operator, replayed by the always-wave reference policy.

    ``pose_deg``: the raised arm (per arm joint, without the ``l_``/``r_`` prefix); the
    shoulder yaw then swings by ``yaw_amplitude_deg`` around it at ``frequency_hz``.
    """

    pose_deg: tuple[tuple[str, float], ...] = (
        ("shoulder_pitch", -60.0), ("shoulder_roll", 60.0), ("shoulder_yaw", 0.0), ("elbow", 90.0),
    )  # fmt: skip
    # 17 deg at 0.45 Hz peaks at 48 deg/s, 80 % of the gate's step cap on the shoulder (60
    # deg/s), so a gated policy that lags can catch up; the palm swings 0.082 m, past the
    # predicate's 0.05 m, and the 2.2 s period fits its 2 reversals in 3 s. The earlier 25 deg
    # at 0.6 Hz asked 94 deg/s and ran at the cap (measured against it: ExpertConfig). At 1.2 Hz
    # the capped wave kept +-10 deg, and a policy that reproduced half of it failed the 5 cm
    # side-to-side predicate.
    yaw_amplitude_deg: float = 17.0
    frequency_hz: float = 0.45


WAVE = WaveShape()
