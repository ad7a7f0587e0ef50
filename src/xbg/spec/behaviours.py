"""Behaviour labels. Ids are stable: datasets store ``behaviour_id`` per frame."""

from __future__ import annotations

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
UNKNOWN_ID = -1


def behaviour_id(name: str | None) -> int:
    """Stable id of ``name``; ``None`` or ``"unknown"`` -> -1."""
    if name is None or name == "unknown":
        return UNKNOWN_ID
    try:
        return BEHAVIOURS.index(name)
    except ValueError:
        raise ValueError(f"unknown behaviour {name!r}; known: {', '.join(BEHAVIOURS)}") from None


def behaviour_name(index: int) -> str:
    return "unknown" if index == UNKNOWN_ID else BEHAVIOURS[index]
