"""Latest-wins previews of the target, dubber and composite frames (napari's layer slicer).

The main thread builds an immutable :class:`PreviewRequest` with an id; one
render thread renders it; a newer request cancels the pending one (its
cancel event is set, so a renderer that checks it stops early) and a response
whose id is not the latest is dropped. The current frame comes first, then its
neighbours are rendered ahead into a small cache. ``synchronous=True`` renders
inline, for tests.

An edit invalidates a range of frames: a render that started before it is
dropped only if its frame lies in that range (any other frame is still
right), so the latest requested frame is always delivered.

The renders run on the service's own one-thread pool, at normal priority:
the window's other background work runs at a lower one
(:mod:`vdub_studio.gui.workers`), and previews are what the editor is
waiting for (playback keeps up only if they get their share of the CPU).
"""

from __future__ import annotations

import threading
from collections import OrderedDict, deque
from dataclasses import dataclass, field

import numpy as np
from PySide6.QtCore import QObject, QRunnable, QThreadPool, Signal

from vdub_studio.core.errors import Cancelled, VdubError
from vdub_studio.core.project import ProjectSnapshot


class _Bridge(QObject):
    """Signals of one render job, emitted from the render thread, delivered on the GUI thread."""

    yielded = Signal(object)
    errored = Signal(object)
    finished = Signal()


class _RenderJob(QRunnable):
    """Runs one generator of renders; each item, an error and the end go out through ``bridge``."""

    def __init__(self, items, bridge: _Bridge) -> None:
        super().__init__()
        self.setAutoDelete(False)   # the service holds it until ``finished``
        self.items, self.bridge = items, bridge

    def run(self) -> None:
        try:
            for item in self.items:
                self.bridge.yielded.emit(item)
        except Exception as exc:  # reported to the window, never raised in the pool thread
            self.bridge.errored.emit(exc)
        finally:
            self.bridge.finished.emit()


@dataclass(frozen=True)
class PreviewRequest:
    """One frame to show: its id, the frame, the neighbours to prefetch afterwards, and the document.

    ``doc`` is the project's snapshot when the frame was asked for (taken on
    the GUI thread): the worker renders it, never the live project.
    """

    request_id: int
    frame: int
    neighbours: tuple[int, ...] = ()
    cancel: threading.Event = field(default_factory=threading.Event, compare=False)
    doc: ProjectSnapshot | None = field(default=None, compare=False)


@dataclass(frozen=True)
class PreviewResult:
    """The three images of one frame (any may be None when unavailable)."""

    request_id: int
    frame: int
    target: np.ndarray | None
    dubber: np.ndarray | None
    composite: np.ndarray | None


def _ro(a):
    if a is None:
        return None
    a = np.ascontiguousarray(a, dtype=np.uint8)
    a.setflags(write=False)
    return a


def render_frame(session, frame: int, cancel: threading.Event | None = None,
                 doc: ProjectSnapshot | None = None) -> tuple:
    """Read and composite one frame of the document ``doc`` from a session (runs in the worker)."""
    target = session.source_frame("target", frame, doc=doc)
    dubber = session.source_frame("dubber", frame, doc=doc)
    if cancel is not None and cancel.is_set():
        raise Cancelled()
    composite = session.composite_frame(frame, cancel=cancel, doc=doc)
    return _ro(target), _ro(dubber), _ro(composite)


class PreviewService(QObject):
    """Owns the preview worker and a frame cache; emits ``frame_ready`` for the latest request."""

    frame_ready = Signal(PreviewResult)
    render_failed = Signal(str)

    def __init__(self, session, *, neighbours: int = 2, cache_size: int = 48, synchronous: bool = False,
                 parent: QObject | None = None) -> None:
        super().__init__(parent)
        self.session = session
        self.neighbours = neighbours
        self.synchronous = synchronous
        self.cache: OrderedDict[int, PreviewResult] = OrderedDict()
        self.cache_size = cache_size
        self.latest: PreviewRequest | None = None
        self.pending: PreviewRequest | None = None
        self.dropped = 0
        self._next_id = 0
        self._generation = 0
        #: (generation, start, stop) of the recent invalidations; older renders are checked against them
        self._invalidations: deque[tuple[int, int, int]] = deque(maxlen=256)
        self._worker = None
        self._pool = QThreadPool(self)
        self._pool.setMaxThreadCount(1)
        #: The frame the worker is rendering now (None when idle); set by the worker thread.
        self._rendering: int | None = None
        #: Id of the latest request already shown (a frame is emitted once per request).
        self._delivered = 0

    # --------------------------------------------------------------- API
    def request(self, frame: int) -> int:
        """Show ``frame`` as soon as possible; returns the request id."""
        self._next_id += 1
        n = self.session.timebase.n_frames
        ahead = tuple(f for f in range(frame + 1, frame + 1 + self.neighbours) if f < n)
        req = PreviewRequest(self._next_id, int(frame), ahead, doc=self.session.project.snapshot())
        if self.latest is not None and self._rendering not in (req.frame,) + ahead:
            # the render in flight is of no use for this request; one of this frame or just
            # ahead of it (playback) is kept: cancelling it would throw away the next frame
            self.latest.cancel.set()
        self.latest = req
        hit = self.cache.get(req.frame)
        if hit is not None:
            self.cache.move_to_end(req.frame)
            self._delivered = req.request_id
            self.frame_ready.emit(PreviewResult(req.request_id, hit.frame, hit.target, hit.dubber, hit.composite))
            self._prefetch(req)
            return req.request_id
        if self.synchronous:
            self._run_sync(req)
        elif self._worker is None:
            self._start(req)
        else:
            self.pending = req
        return req.request_id

    def invalidate(self, start: int, stop: int) -> None:
        """Forget cached frames in ``[start, stop)`` and re-render the current one if it is inside.

        A render in flight is kept when its frame is outside the range.
        """
        self._generation += 1
        self._invalidations.append((self._generation, int(start), int(stop)))
        for f in [f for f in self.cache if start <= f < stop]:
            del self.cache[f]
        if self.latest is not None and start <= self.latest.frame < stop:
            self.request(self.latest.frame)

    def wait(self, timeout_ms: int = 5000) -> None:
        """Block until the worker is idle (tests and shutdown)."""
        from PySide6.QtCore import QCoreApplication, QDeadlineTimer, QThread

        deadline = QDeadlineTimer(timeout_ms)
        while (self._worker is not None or self.pending is not None) and not deadline.hasExpired():
            QCoreApplication.processEvents()
            QThread.msleep(2)
        self._pool.waitForDone(max(int(deadline.remainingTime()), 0))

    # ------------------------------------------------------------ worker
    def _job(self, req: PreviewRequest, generation: int):
        """Render the current frame, then (unless cancelled) the neighbours; yields each."""
        for f in (req.frame,) + req.neighbours:
            if f != req.frame and (req.cancel.is_set() or f in self.cache):
                continue
            self._rendering = f
            try:
                images = render_frame(self.session, f, req.cancel, req.doc)
            except Cancelled:
                return
            finally:
                self._rendering = None
            yield req, generation, f, images

    def _run_sync(self, req: PreviewRequest) -> None:
        try:
            for item in self._job(req, self._generation):
                self._done(item)
        except VdubError as exc:
            self.render_failed.emit(str(exc))

    def _start(self, req: PreviewRequest) -> None:
        bridge = _Bridge()
        bridge.yielded.connect(self._done)
        bridge.errored.connect(lambda exc: self.render_failed.emit(str(exc)))
        bridge.finished.connect(self._finished)
        job = _RenderJob(self._job(req, self._generation), bridge)
        self._worker = job
        self._pool.start(job)

    def _finished(self) -> None:
        self._worker = None
        req, self.pending = self.pending, None
        if req is not None and req is self.latest:
            if req.frame not in self.cache:
                self._start(req)
                return
            if self._delivered != req.request_id:
                self.request(req.frame)
                return
        if self.latest is not None:
            self._prefetch(self.latest)   # keep ahead of the playhead

    def _stale(self, f: int, generation: int) -> bool:
        """Whether frame ``f``, rendered from the state of ``generation``, was invalidated since."""
        if generation == self._generation:
            return False
        log = self._invalidations
        if not log or log[0][0] > generation + 1:
            return True                # older than the log: assume the worst
        return any(g > generation and a <= f < b for g, a, b in log)

    def _done(self, payload) -> None:
        req, generation, f, (t, d, c) = payload
        if self._stale(f, generation):
            self.dropped += 1          # rendered before an edit of this frame: worthless now
            return
        self.cache[f] = PreviewResult(req.request_id, f, t, d, c)
        self.cache.move_to_end(f)
        while len(self.cache) > self.cache_size:
            self.cache.popitem(last=False)
        latest = self.latest
        if latest is not None and f == latest.frame and self._delivered != latest.request_id:
            # the frame asked for last, whichever request rendered it (a neighbour of the
            # previous one during playback)
            self._delivered = latest.request_id
            r = self.cache[f]
            self.frame_ready.emit(PreviewResult(latest.request_id, f, r.target, r.dubber, r.composite))
        elif f == req.frame and (latest is None or req.request_id != latest.request_id):
            self.dropped += 1

    def _prefetch(self, req: PreviewRequest) -> None:
        missing = tuple(f for f in req.neighbours if f not in self.cache)
        if missing and not self.synchronous and self._worker is None:
            self._start(PreviewRequest(req.request_id, missing[0], missing[1:], req.cancel, req.doc))
