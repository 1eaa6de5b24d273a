"""Child processes that end when their parent ends, however it ends (a sweep's workers, the
compile helper of ``quadform.compilejobs``).

``die_with_parent(parent)`` in the child: Linux's ``PR_SET_PDEATHSIG`` (SIGKILL when the parent
dies), and a watchdog thread as a fallback where prctl is missing (it checks every
``WATCH_PERIOD`` that the process was not re-parented).
"""
from __future__ import annotations

import os
import signal
import sys
import threading
import time

#: how often the fallback watchdog checks that the parent is alive (s)
WATCH_PERIOD = 0.5
#: prctl's option (0 disables it: the watchdog alone, for tests)
_PR_SET_PDEATHSIG = 1


def die_with_parent(parent: int) -> None:
    """Make this process end when process ``parent`` (its parent) ends."""
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        except (OSError, AttributeError):
            pass  # no prctl: the watchdog below
    ppid = os.getppid()
    if ppid != parent and not _alive(parent):
        os._exit(1)  # the parent died before we could watch it
    threading.Thread(target=_watch, args=(ppid,), name="quadform-parent-watch", daemon=True).start()


def _watch(ppid: int) -> None:
    while True:
        time.sleep(WATCH_PERIOD)
        if os.getppid() != ppid:  # re-parented: the parent is gone
            os._exit(1)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True
