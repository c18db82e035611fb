"""What the renderer takes from retrieved target frames, kept on disk instead of in memory.

:meth:`~vdub_studio.pipeline.appearance.ShotRenderer.prepare` reads, in one
forward pass, every target frame an export draws on, and keeps what the render
takes from each (the detail ratio in the mouth's texel box, the interior's
mouth crop). Kept in memory that grew by about 0.2 MB per retrieved frame
(docs/benchmarks.md): a 10-minute shot that draws on thousands of frames would
hold gigabytes. A :class:`FrameStore` appends them to one temporary file and
reads them back with ``pread`` (no mapping, so nothing stays resident); the
renderer's memory cache in front of it is bounded by bytes.
"""

from __future__ import annotations

import os
import tempfile
import threading
from collections.abc import Hashable

import numpy as np

__all__ = ["FrameStore"]


class FrameStore:
    """Arrays (or tuples of arrays and floats) stored under hashable keys in a temporary file.

    Examples
    --------
    >>> with FrameStore() as store:
    ...     store.put(("detail", 3), (np.arange(4.0), 0.5))
    ...     crop, luma = store.get(("detail", 3))
    >>> crop.tolist(), luma
    ([0.0, 1.0, 2.0, 3.0], 0.5)
    """

    def __init__(self, folder: str | os.PathLike | None = None) -> None:
        fd, name = tempfile.mkstemp(prefix="vdub-frames-", suffix=".bin", dir=folder)
        os.unlink(name)  # nothing is left behind, whatever ends the process
        self._fd: int | None = fd
        self._end = 0
        self._index: dict[Hashable, tuple] = {}
        self._lock = threading.Lock()

    def __len__(self) -> int:
        return len(self._index)

    def __contains__(self, key: Hashable) -> bool:
        return key in self._index

    @property
    def nbytes(self) -> int:
        """Bytes written to the file."""
        return self._end

    def put(self, key: Hashable, value) -> None:
        """Store ``value`` (an array, None, or a tuple of arrays, floats and None) under ``key``."""
        parts = value if isinstance(value, tuple) else (value,)
        layout, blobs = [], []
        for p in parts:
            if isinstance(p, np.ndarray):
                a = np.ascontiguousarray(p)
                layout.append(("a", a.dtype.str, a.shape, a.nbytes))
                blobs.append(a.tobytes())
            else:
                layout.append(("v", p))
        data = b"".join(blobs)
        with self._lock:
            if self._fd is None:
                raise ValueError("the frame store is closed")
            os.pwrite(self._fd, data, self._end)
            self._index[key] = (self._end, tuple(layout), isinstance(value, tuple))
            self._end += len(data)

    def get(self, key: Hashable, default=None):
        """The value stored under ``key`` (fresh, writable arrays), or ``default``."""
        entry = self._index.get(key)
        if entry is None or self._fd is None:
            return default
        offset, layout, is_tuple = entry
        size = sum(item[3] for item in layout if item[0] == "a")
        data = os.pread(self._fd, size, offset)
        out, at = [], 0
        for item in layout:
            if item[0] == "a":
                _, dtype, shape, n = item
                out.append(np.frombuffer(data, dtype=np.dtype(dtype), count=int(np.prod(shape, dtype=np.int64)),
                                         offset=at).reshape(shape).copy())
                at += n
            else:
                out.append(item[1])
        return tuple(out) if is_tuple else out[0]

    def clear(self) -> None:
        """Forget every entry (the file is truncated)."""
        with self._lock:
            self._index.clear()
            self._end = 0
            if self._fd is not None:
                os.ftruncate(self._fd, 0)

    def close(self) -> None:
        """Release the file (idempotent)."""
        with self._lock:
            if self._fd is not None:
                os.close(self._fd)
                self._fd = None
            self._index.clear()

    def __enter__(self) -> "FrameStore":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
