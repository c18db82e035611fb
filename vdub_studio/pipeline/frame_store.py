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

__all__ = ["FrameStore", "KeptFrames"]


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


class KeptFrames:
    """What the renderer takes from retrieved frames, kept in the project's cache between renders.

    :class:`FrameStore` lives as long as one renderer; this keeps the same values
    (the detail ratio in the mouth's texel box, the interior's mouth crop) as
    ``.npz`` results of the project's :class:`~vdub_studio.pipeline.cache.StageCache`,
    one per kind and frame, under a key made from the content of what they
    derive from (the target's capture, the appearance). A re-render of the
    analysed shot, or another export of it, finds them there and decodes
    nothing for them (docs/architecture.md, "Rendering an export"). Like any
    cached result they are disposable: one that cannot be read is computed again.

    Parameters
    ----------
    cache : StageCache
    keys : dict
        The content key of each kind (``{"detail": ..., "interior": ...}``);
        a kind missing here is not kept.

    Examples
    --------
    >>> import tempfile
    >>> from vdub_studio.pipeline.cache import StageCache
    >>> kept = KeptFrames(StageCache(tempfile.mkdtemp()), {"interior": "k"})
    >>> kept.put(("interior", 7), (np.zeros((2, 2, 3), np.uint8), np.ones((20, 2)), 0.5))
    True
    >>> ("interior", 7) in kept, ("detail", 7) in kept
    (True, False)
    >>> crop, poly, luma = kept.get(("interior", 7))
    >>> crop.shape, luma
    ((2, 2, 3), 0.5)
    """

    def __init__(self, cache, keys: dict[str, str]) -> None:
        self._cache = cache
        self._keys = dict(keys)

    def _key(self, key) -> str | None:
        if not (isinstance(key, tuple) and len(key) == 2 and key[0] in self._keys):
            return None
        return f"{self._keys[key[0]]}-f{int(key[1]):07d}"

    def __contains__(self, key) -> bool:
        k = self._key(key)
        return k is not None and self._cache.has(k)

    def put(self, key, value) -> bool:
        """Keep ``value`` (an array, None, or a tuple of arrays, floats and None); return whether it was kept."""
        k = self._key(key)
        if k is None:
            return False
        parts = value if isinstance(value, tuple) else (value,)
        arrays = {"tuple": np.array(isinstance(value, tuple))}
        for i, p in enumerate(parts):
            if p is None:
                arrays[f"none{i}"] = np.array(True)
            else:
                arrays[f"p{i}"] = np.asarray(p)
        arrays["n"] = np.array(len(parts))
        return self._cache.put(k, arrays)

    def get(self, key, default=None):
        """The value kept under ``key`` (writable arrays; floats as floats), or ``default``."""
        k = self._key(key)
        hit = None if k is None else self._cache.get(k)
        if hit is None:
            return default
        try:
            out = []
            for i in range(int(hit["n"])):
                if f"none{i}" in hit:
                    out.append(None)
                    continue
                a = hit[f"p{i}"]
                out.append(float(a) if a.ndim == 0 else np.array(a))
            return tuple(out) if bool(hit["tuple"]) else out[0]
        except (KeyError, ValueError, TypeError):   # damaged: computed again
            self._cache.drop(k)
            return default
