"""Progress reporting and cancellation shared by every stage.

A stage receives a :class:`Progress` and calls :meth:`Progress.update`
between units of work. ``update`` raises :class:`~vdub_studio.core.errors.Cancelled`
once cancellation was requested, so a stage stops within one unit of work.
Progress objects are Qt-free; the GUI and the command line each attach a
callback of their own.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass, field

from vdub_studio.core.errors import Cancelled

#: Signature of a progress callback: ``(fraction in [0, 1], message)``.
ProgressCallback = Callable[[float, str], None]


@dataclass
class Progress:
    """Progress sink and cancel token.

    Parameters
    ----------
    callback : callable, optional
        Called as ``callback(fraction, message)`` on each update.
    cancel_event : threading.Event, optional
        Set it (from any thread) to request cancellation.
    start, stop : float
        The sub-range of the parent's [0, 1] that this object reports into.

    Examples
    --------
    >>> seen = []
    >>> p = Progress(lambda f, m: seen.append(round(f, 2)))
    >>> half = p.sub(0.5, 1.0)
    >>> half.update(1, 2)
    >>> seen
    [0.75]
    """

    callback: ProgressCallback | None = None
    cancel_event: threading.Event = field(default_factory=threading.Event)
    start: float = 0.0
    stop: float = 1.0
    message: str = ""

    def update(self, done: float, total: float | None = None, message: str | None = None) -> None:
        """Report ``done`` of ``total`` units (or a fraction when ``total`` is None).

        Raises
        ------
        Cancelled
            If cancellation was requested.
        """
        if self.cancel_event.is_set():
            raise Cancelled()
        if message is not None:
            self.message = message
        frac = float(done) if total is None else (float(done) / total if total else 1.0)
        frac = min(max(frac, 0.0), 1.0)
        if self.callback is not None:
            self.callback(self.start + (self.stop - self.start) * frac, self.message)

    def check(self) -> None:
        """Raise :class:`Cancelled` if cancellation was requested."""
        if self.cancel_event.is_set():
            raise Cancelled()

    def cancel(self) -> None:
        """Request cancellation (thread-safe)."""
        self.cancel_event.set()

    @property
    def cancelled(self) -> bool:
        """Whether cancellation was requested."""
        return self.cancel_event.is_set()

    def sub(self, start: float, stop: float, message: str | None = None) -> "Progress":
        """A child that maps its own [0, 1] onto ``[start, stop]`` of this one."""
        span = self.stop - self.start
        return Progress(
            callback=self.callback,
            cancel_event=self.cancel_event,
            start=self.start + span * start,
            stop=self.start + span * stop,
            message=self.message if message is None else message,
        )


def null_progress() -> Progress:
    """A progress object that reports nowhere and is never cancelled."""
    return Progress()
