"""Worker processes that die with their parent.

A pool's workers outlive a parent killed with SIGKILL (no ``atexit``, no ``finally``): they sleep
on, holding memory (94 MB each for ``xbg ingest``'s PNG decoders) until killed by hand. Each
worker of ``xbg``'s pools asks the kernel at its start to send it SIGKILL when its parent dies
(Linux ``prctl(PR_SET_PDEATHSIG)``); elsewhere nothing changes.
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys

PR_SET_PDEATHSIG = 1


def die_with_parent() -> None:
    """Call first thing in a worker process (a pool's ``initializer``). If the parent is
    already gone by then, exit at once."""
    if not sys.platform.startswith("linux"):
        return
    parent = os.getppid()
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) != 0:
        return  # not granted: the worker behaves as before
    if os.getppid() != parent or parent == 1:  # the parent died before the request took hold
        os._exit(1)


__all__ = ["die_with_parent"]
