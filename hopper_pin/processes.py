"""Child processes that end with their parent, however the parent ends (SIGKILL included).

On Linux the kernel sends the child SIGTERM when its parent dies (``prctl(PR_SET_PDEATHSIG)``);
on every system a watchdog thread ends it once it has been re-parented. The Meshcat server and
the workers of the commands' process pools use this.
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys
import threading
import time

PR_SET_PDEATHSIG = 1
WATCHDOG_PERIOD = 0.25


def die_with_parent(parent: int) -> None:
    """SIGTERM to this process as soon as ``parent`` is no longer its parent."""
    if sys.platform.startswith("linux"):
        try:
            ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
        except (OSError, AttributeError):
            pass

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(WATCHDOG_PERIOD)
        os.kill(os.getpid(), signal.SIGTERM)

    threading.Thread(target=watch, name="parent-watchdog", daemon=True).start()
    if os.getppid() != parent:  # the parent died before the guard was in place
        os.kill(os.getpid(), signal.SIGTERM)


def pool_worker() -> None:
    """Initializer of a command's pool workers: Ctrl-C is the parent's to handle (the worker
    ignores SIGINT), and the worker ends with the parent."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    die_with_parent(os.getppid())
