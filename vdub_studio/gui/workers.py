"""Background workers that yield the CPU to the GUI thread.

The window's background work (motion refreshes after an edit, job threads,
spectrograms, face scans) starts through :func:`background_worker`: a superqt
worker whose thread first lowers its own scheduling priority. On two busy
cores the GUI thread then wins the CPU when it wakes for an event instead of
waiting behind that work; on an idle machine nothing changes. On Linux the
nice value is per thread; elsewhere the call does nothing.

A pool thread cannot raise its priority again, so the previews, which the
editor waits for, do not run here: they have their own one-thread pool at
normal priority (:class:`~vdub_studio.gui.review.preview.PreviewService`).
"""

from __future__ import annotations

import functools
import inspect
import os
import sys
import threading
from collections.abc import Callable

from superqt.utils import create_worker

#: Nice value of the window's worker threads (the GUI thread stays at the process's own).
BACKGROUND_NICE = 5


def lower_priority(nice: int = BACKGROUND_NICE) -> bool:
    """Give the calling thread at least ``nice`` (Linux); True when its nice value is now that or more.

    A thread may always lower its own priority; it cannot raise it back without
    privileges, which is why only pool threads that serve background work call this.
    """
    if sys.platform != "linux":
        return False
    tid = threading.get_native_id()
    try:
        if os.getpriority(os.PRIO_PROCESS, tid) < nice:
            os.setpriority(os.PRIO_PROCESS, tid, nice)
        return os.getpriority(os.PRIO_PROCESS, tid) >= nice
    except OSError:
        return False


def background_worker(fn: Callable, *args, **kwargs):
    """``superqt.utils.create_worker(fn, ...)`` whose thread runs at :data:`BACKGROUND_NICE`.

    Generator functions stay generators (superqt then yields their items), so
    the returned worker has the same signals as ``create_worker``'s.
    """
    if inspect.isgeneratorfunction(fn):
        @functools.wraps(fn)
        def target(*a, **k):
            lower_priority()
            return (yield from fn(*a, **k))
    else:
        @functools.wraps(fn)
        def target(*a, **k):
            lower_priority()
            return fn(*a, **k)
    return create_worker(target, *args, **kwargs)
