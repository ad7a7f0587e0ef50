"""Typed errors. Every data error names where it happened and what was expected."""

from __future__ import annotations


class XbgError(Exception):
    """Base class of every error xbg raises on purpose."""


class DataError(XbgError):
    """Bad input data: names the source (file or episode), the frame and field when known."""

    def __init__(
        self,
        reason: str,
        *,
        source: str | None = None,
        frame: int | None = None,
        field: str | None = None,
    ) -> None:
        self.reason = reason
        self.source = source
        self.frame = frame
        self.field = field
        where = [part for part in (
            source,
            None if frame is None else f"frame {frame}",
            None if field is None else f"field {field!r}",
        ) if part]
        super().__init__(f"{', '.join(where)}: {reason}" if where else reason)


class CheckpointError(XbgError):
    """A checkpoint is missing, corrupted, unsafe (pickle) or does not match the robot/config."""
