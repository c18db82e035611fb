"""The C heap's policy for large buffers, so that a long shot's memory stays flat.

A dub allocates and frees a few megabytes per frame (decoded frames, their RGB
conversions, crops) on several threads. glibc's ``malloc`` serves blocks above
its *mmap threshold* with ``mmap`` and returns them to the system when freed,
but it raises that threshold each time such a block is freed (up to 32 MB on
64-bit). After the first frames, frame buffers therefore come from the heaps
of the threads' arenas, where freed space is kept and fragments: the resident
memory of a 10-minute 1080p shot's tracking grew by 0.1 to 0.7 MB a frame,
while the same work with the threshold fixed at 1 MiB stayed flat
(``docs/benchmarks.md``, "Long shots"). The cost is an ``mmap`` and ``munmap``
per large buffer: about 5 % more system time in the tracking stage.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import sys

#: Blocks of at least this many bytes are mapped on their own and returned when freed.
MMAP_THRESHOLD = 1 << 20

_M_MMAP_THRESHOLD = -3   # glibc's mallopt parameter (malloc.h)
_applied: list[bool] = []


def keep_large_buffers_mapped(threshold: int = MMAP_THRESHOLD) -> bool:
    """Fix glibc's mmap threshold at ``threshold`` bytes for this process; True when applied.

    Without glibc (macOS, Windows, musl) nothing is changed and False is
    returned. Calling it again does nothing.

    Examples
    --------
    >>> isinstance(keep_large_buffers_mapped(), bool)
    True
    """
    if _applied:
        return _applied[0]
    ok = False
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
            mallopt = libc.mallopt
        except (OSError, AttributeError):
            mallopt = None
        if mallopt is not None:
            mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
            ok = bool(mallopt(_M_MMAP_THRESHOLD, int(threshold)))
    _applied.append(ok)
    return ok
