"""A watchdog thread for a tick that never ends (hung inference, a blocked driver call).

The loop is synchronous: a forward pass that hangs would keep the last command on the robot
indefinitely. ``DeadlineGuard`` watches the current tick from a second thread; when a tick
has run ``deadline_s`` on the loop clock without finishing, it sends the HOLD command (last
safe joint targets, walking goal 0) once through the same backend, under the same lock the
loop writes with (FI-13, R-13). The loop then discards the late result (the gate's deadline
check) when the tick finally ends.
"""

from __future__ import annotations

import logging
import threading
from types import TracebackType

from xbg.runtime.backend import Backend
from xbg.runtime.clock import Clock
from xbg.spec.control import Command

log = logging.getLogger(__name__)


class DeadlineGuard:
    """Use as a context manager around the loop; ``begin``/``end`` bracket each tick."""

    def __init__(self, backend: Backend, clock: Clock, *, deadline_s: float, poll_s: float = 0.005) -> None:
        self.backend = backend
        self.clock = clock
        self.deadline_s = deadline_s
        self.poll_s = poll_s
        self.write_lock = threading.Lock()
        """Held for every backend write, by the loop and by the guard."""
        self.fired = 0
        self._state = threading.Lock()
        self._start_s: float | None = None
        self._hold: Command | None = None
        self._done = False
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._watch, name="xbg-deadline-guard", daemon=True)

    def __enter__(self) -> DeadlineGuard:
        self._thread.start()
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None) -> None:
        self._stop.set()
        self._thread.join(timeout=1.0)

    def begin(self, start_s: float, hold: Command | None) -> None:
        """A tick started at ``start_s``; ``hold`` is what to send if it hangs."""
        with self._state:
            self._start_s, self._hold, self._done = start_s, hold, False

    def end(self) -> None:
        with self._state:
            self._start_s = None

    def _watch(self) -> None:
        while not self._stop.wait(self.poll_s):
            with self._state:
                start, hold = self._start_s, self._hold
                due = start is not None and not self._done and self.clock.now_s() - start > self.deadline_s
                if due:
                    self._done = True
            if due and hold is not None:
                self._send_hold(hold)

    def _send_hold(self, hold: Command) -> None:
        self.fired += 1
        log.warning("tick overran %.0f ms: sending HOLD from the deadline guard", self.deadline_s * 1e3)
        with self.write_lock:
            try:
                self.backend.send(hold.joint_ref_rad, hold.walk_goal)
            except Exception as exc:
                log.warning("deadline-guard HOLD write failed: %s", exc)
