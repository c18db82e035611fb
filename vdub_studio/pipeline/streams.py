"""Overlapping decode, render and encode of a shot on separate threads.

Decoding and encoding (FFmpeg) and most of the rendering (NumPy, OpenCV)
release the GIL, so on two cores the three run side by side. Queues are
bounded, so only a few frames are ever in flight: memory does not grow with
the length of the shot.
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Callable, Iterable, Iterator
from typing import Any

_END = object()


class _Failure:
    def __init__(self, exc: BaseException) -> None:
        self.exc = exc


def prefetch(items: Iterable[Any], *, depth: int = 4) -> Iterator[Any]:
    """Iterate ``items`` on a background thread, ``depth`` items ahead.

    Exceptions raised by the iterable are re-raised here; closing the
    returned generator (or an exception in the consumer) stops the thread.

    Examples
    --------
    >>> list(prefetch(range(5)))
    [0, 1, 2, 3, 4]
    """
    q: queue.Queue = queue.Queue(maxsize=depth)
    stop = threading.Event()

    def put(x) -> bool:
        while not stop.is_set():
            try:
                q.put(x, timeout=0.1)
                return True
            except queue.Full:
                continue
        return False

    def work() -> None:
        try:
            for x in items:
                if not put(x):
                    return
            put(_END)
        except BaseException as exc:  # handed to the consumer
            put(_Failure(exc))

    th = threading.Thread(target=work, name="vdub-prefetch", daemon=True)
    th.start()
    try:
        while True:
            x = q.get()
            if x is _END:
                return
            if isinstance(x, _Failure):
                raise x.exc
            yield x
    finally:
        stop.set()
        while True:   # free a put the thread may be blocked in: it sees the stop at once, not after its timeout
            try:
                q.get_nowait()
            except queue.Empty:
                break
        th.join(timeout=5)


class BackgroundSink:
    """Call ``consume(item)`` for each :meth:`put` item on a background thread.

    :meth:`put` blocks when ``depth`` items wait; an exception in ``consume``
    is re-raised by the next :meth:`put` or by :meth:`close`.

    Examples
    --------
    >>> seen = []
    >>> with BackgroundSink(seen.append) as sink:
    ...     for i in range(3):
    ...         sink.put(i)
    >>> seen
    [0, 1, 2]
    """

    def __init__(self, consume: Callable[[Any], None], *, depth: int = 4) -> None:
        self._consume = consume
        self._q: queue.Queue = queue.Queue(maxsize=depth)
        self._error: BaseException | None = None
        self._th = threading.Thread(target=self._work, name="vdub-sink", daemon=True)
        self._th.start()

    def _work(self) -> None:
        while True:
            x = self._q.get()
            if x is _END:
                return
            if self._error is None:
                try:
                    self._consume(x)
                except BaseException as exc:
                    self._error = exc

    def put(self, item: Any) -> None:
        """Queue ``item`` (blocks while the queue is full)."""
        if self._error is not None:
            raise self._error
        self._q.put(item)

    def close(self) -> None:
        """Wait for every queued item to be consumed; re-raise a failure."""
        self._q.put(_END)
        self._th.join()
        if self._error is not None:
            raise self._error

    def __enter__(self) -> "BackgroundSink":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:  # the run failed or was cancelled: drop what is queued (it would be thrown away) and stop
            if self._error is None:
                self._error = exc if exc is not None else RuntimeError("stopped")
            self._q.put(_END)
            self._th.join()
