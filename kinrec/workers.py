"""Worker processes that die with their parent (``--jobs``): a pool initializer.

A ``ProcessPoolExecutor`` worker outlives a parent killed by SIGKILL or SIGTERM (the pool's shutdown
never runs), and keeps a core busy for minutes. ``die_with_parent`` - given as the pool's
``initializer``, or called first in one - asks Linux to send the worker SIGKILL when its parent dies
(``prctl(PR_SET_PDEATHSIG)``), and on every system also starts a watchdog thread that exits the
worker once its parent process is gone (it is re-parented, so ``os.getppid()`` changes).

Linux sends the signal when the *thread* that started the worker ends, so a pool must be used from
the thread that lives as long as it (the main thread, as ``kinrec`` does).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import signal
import sys
import threading

PR_SET_PDEATHSIG = 1     # <linux/prctl.h>
WATCH_INTERVAL = 0.5     # s between the watchdog's looks at the parent


def _set_parent_death_signal(signum: int) -> bool:
    """``prctl(PR_SET_PDEATHSIG, signum)``; False where there is no prctl (not Linux)."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        return libc.prctl(PR_SET_PDEATHSIG, signum, 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def _watch(parent: int) -> None:
    event = threading.Event()
    while not event.wait(WATCH_INTERVAL):
        if os.getppid() != parent:
            os._exit(1)  # the parent is gone: nobody will read our results


def die_with_parent() -> None:
    """Make this (worker) process exit when its parent process dies. Call it first in the worker.

    Linux: the kernel sends SIGKILL at once when the parent dies (``PR_SET_PDEATHSIG``); elsewhere,
    and as a second line, a daemon thread checks the parent every ``WATCH_INTERVAL`` seconds. A
    parent already gone when this runs (it died while the worker started) ends the worker at once.
    """
    parent = os.getppid()
    _set_parent_death_signal(signal.SIGKILL)
    if os.getppid() != parent:  # died before prctl took effect
        os._exit(1)
    threading.Thread(target=_watch, args=(parent,), name="kinrec-parent-watch", daemon=True).start()
