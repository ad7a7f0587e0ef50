"""Cooperative stop: SIGINT / SIGTERM set a flag the loop checks every tick (R-14).

The handler only sets the flag; the loop then sends zero walk + HOLD, finalises the
recorder and returns, so the process exits 0 with its data on disk.
"""

from __future__ import annotations

import signal
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType


class StopFlag:
    """Set once; records why."""

    def __init__(self) -> None:
        self.requested = False
        self.reason = ""

    def request(self, reason: str) -> None:
        if not self.requested:
            self.requested = True
            self.reason = reason


@contextmanager
def stop_on_signals(
    flag: StopFlag, signals: tuple[signal.Signals, ...] = (signal.SIGINT, signal.SIGTERM)
) -> Iterator[StopFlag]:
    """Route ``signals`` to ``flag.request`` inside the block; restore the old handlers after."""

    def handler(signum: int, _frame: FrameType | None) -> None:
        flag.request(signal.Signals(signum).name)

    previous = {sig: signal.signal(sig, handler) for sig in signals}
    try:
        yield flag
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)
