"""The QUndoStack adapter around the Qt-free commands of ``core.commands``.

A command is done once before it enters the stack, so a command that rejects
its input (a ``ValueError``) never becomes an undo step; the editor sees the
message instead.

With a pipeline Session an edit has two parts: :meth:`Session.edit` changes
the project (fast, on the GUI thread, so the timeline, curves and inspector
show the edit at once) and :meth:`Session.refresh` updates the motion around
it (measured: about 150 ms at 512x512, a local retrieval re-solve and the
closure enforcement). ``background=True`` runs the refreshes in order on one
superqt worker at a time, merging those still waiting into one; the previews
are dropped (``frames_changed``) when a refresh ends.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable, Hashable

from PySide6.QtCore import QObject, Signal
from PySide6.QtGui import QUndoCommand, QUndoStack

from vdub_studio.core.commands import Aspect, Change, Command, Document, FrameRange
from vdub_studio.gui.workers import background_worker
from vdub_studio.pipeline.editing import EditingSession

class GestureClock:
    """Gesture tokens for the spin boxes: the edits of one gesture merge into one undo step.

    Successive committed values of one control (``key``) less than ``gap_s``
    apart (an arrow held down, a burst of clicks or wheel steps) share a token;
    a pause, an edit of another control or :meth:`end` (connect it to the
    spin box's ``editingFinished``) starts a new gesture. With keyboard
    tracking off a typed value is committed once (Enter or leaving the field).

    Examples
    --------
    >>> t = iter([0.0, 0.3, 0.5, 2.0]).__next__
    >>> g = GestureClock(clock=t)
    >>> [g.token("w_f"), g.token("w_f"), g.token("w_m"), g.token("w_m")]
    [1, 1, 2, 3]
    """

    def __init__(self, gap_s: float = 1.0, clock: Callable[[], float] = time.monotonic) -> None:
        self.gap_s, self.clock = gap_s, clock
        self._key: Hashable = None
        self._last = -float("inf")
        self._n = 0

    def token(self, key: Hashable) -> int:
        """The gesture token of an edit of ``key`` made now."""
        now = self.clock()
        if key != self._key or now - self._last > self.gap_s:
            self._n += 1
            self._key = key
        self._last = now
        return self._n

    def end(self) -> None:
        """End the current gesture (a typed value was committed): the next edit starts a new one."""
        self._key = None


class UndoCommandAdapter(QUndoCommand):
    """Puts one core command on a QUndoStack; merging is the command's own."""

    def __init__(self, cmd, controller: "EditController") -> None:
        super().__init__(cmd.text)
        self.cmd = cmd
        self._controller = controller
        self._skip_first_redo = True

    def id(self) -> int:  # noqa: A003 - Qt's name
        return int(self.cmd.id)

    def redo(self) -> None:
        if self._skip_first_redo:
            self._skip_first_redo = False
            return
        self._controller._run(self.cmd, undo=False)

    def undo(self) -> None:
        self._controller._run(self.cmd, undo=True)

    def mergeWith(self, other: QUndoCommand) -> bool:
        return isinstance(other, UndoCommandAdapter) and bool(self.cmd.merge_with(other.cmd))


class EditController(QObject):
    """The only place the GUI changes the project: views request, this pushes commands.

    Every edit's :class:`~vdub_studio.core.commands.Change` is announced as
    ``changed`` and through the signal of each aspect it touched
    (:meth:`aspect_signals`): a view listens to the aspects it shows.
    """

    frames_changed = Signal(int, int)     #: [start, stop) target frames to re-render
    changed = Signal(object)              #: the Change of every edit, undo and redo, as it is made
    events_changed = Signal()
    params_changed = Signal()
    curves_changed = Signal()
    faces_changed = Signal()
    teeth_changed = Signal()
    consent_changed = Signal()
    motion_refreshed = Signal(int, int)   #: a motion update ended; [start, stop) frames may differ
    edit_failed = Signal(str)

    edits_settled = Signal()  #: no refresh is queued or running

    def __init__(self, doc: Document, parent: QObject | None = None, *, session: EditingSession | None = None,
                 background: bool = False) -> None:
        super().__init__(parent)
        self.doc = doc
        self.session = session
        self.background = background and session is not None
        self.stack = QUndoStack(self)
        self._queue: deque = deque()   # (params_before, change) refreshes waiting
        self._signals = self.aspect_signals()
        self._worker = None

    def aspect_signals(self) -> dict:
        """The signal each aspect of the document raises."""
        return {Aspect.EVENTS: self.events_changed, Aspect.PARAMS: self.params_changed,
                Aspect.FACES: self.faces_changed, Aspect.TEETH: self.teeth_changed,
                Aspect.CURVES: self.curves_changed, Aspect.CONSENT: self.consent_changed}

    @property
    def busy(self) -> bool:
        """A motion update is running or waits in the queue."""
        return self._worker is not None or bool(self._queue)

    # ------------------------------------------------------------ model
    def _edit(self, cmd: Command, undo: bool) -> tuple:
        """Change the model now (GUI thread); returns (params_before, change)."""
        if self.session is not None:
            return self.session.edit(cmd, undo=undo)
        before = self.doc.project.params   # a bare document (views tested alone): the edit is all there is
        return before, (cmd.undo(self.doc) if undo else cmd.do(self.doc))

    def _refresh(self, before, change: Change) -> FrameRange:
        """The slow part (worker): what the session redoes for the change (:meth:`Session.refresh`)."""
        if self.session is None:
            return change.frames
        return self.session.refresh(before, change)

    def _run(self, cmd: Command, *, undo: bool, push: bool = False) -> bool:
        try:
            before, change = self._edit(cmd, undo)
        except (ValueError, KeyError) as exc:
            self.edit_failed.emit(str(exc).strip("'\""))
            return False
        if push:
            self.stack.push(UndoCommandAdapter(cmd, self))
        self._model_changed(change)          # the views show the edit at once
        if not self.background:
            self._refreshed((self._refresh(before, change), ""))
            return True
        if self._queue:
            # merge with the refresh still waiting: its (earlier) parameters, the union of the changes
            b0, c0 = self._queue.pop()
            self._queue.append((b0, c0.union(change)))
        else:
            self._queue.append((before, change))
        self._next()
        return True

    def _next(self) -> None:
        if self._worker is not None:
            return
        if not self._queue:
            self.edits_settled.emit()
            return
        before, change = self._queue.popleft()

        def job():
            try:
                return self._refresh(before, change), ""
            except (ValueError, KeyError) as exc:
                return change.frames, str(exc).strip("'\"")

        self._worker = background_worker(job, _ignore_errors=True)
        self._worker.returned.connect(self._refreshed)
        self._worker.errored.connect(lambda exc: self.edit_failed.emit(f"motion update failed: {exc}"))
        self._worker.finished.connect(self._worker_done)
        self._worker.start()

    def _refreshed(self, result) -> None:
        frames, error = result
        if error:
            self.edit_failed.emit(error)
        if len(frames):
            self.frames_changed.emit(frames.start, frames.stop)
            self.motion_refreshed.emit(frames.start, frames.stop)

    def _worker_done(self) -> None:
        self._worker = None
        self._next()

    def wait(self, timeout_ms: int = 10000) -> None:
        """Block until every queued motion update is done (tests, saving, closing)."""
        from PySide6.QtCore import QCoreApplication, QDeadlineTimer, QThread

        deadline = QDeadlineTimer(timeout_ms)
        while self.busy and not deadline.hasExpired():
            QCoreApplication.processEvents()
            QThread.msleep(1)

    def push(self, cmd) -> bool:
        """Do ``cmd`` and record it; False (and ``edit_failed``) when it is refused.

        The model changes at once; with ``background`` the motion update follows on the worker.
        """
        return self._run(cmd, undo=False, push=True)

    def _model_changed(self, change: Change) -> None:
        self.changed.emit(change)
        for aspect in Aspect:   # in a fixed order
            if aspect in change.aspects:
                self._signals[aspect].emit()
