"""The QUndoStack adapter around the Qt-free commands of ``core.commands``.

A command is done once before it enters the stack, so a command that rejects
its input (a ``ValueError``) never becomes an undo step; the editor sees the
message instead.

With a pipeline Session, applying an edit also updates the motion around it
(measured: about 150 ms at 512x512, a local retrieval re-solve and the closure
enforcement). ``background=True`` runs applies and reverts in order on one
superqt worker at a time, so the event loop never waits for them; the undo
step is recorded when the apply succeeded.
"""

from __future__ import annotations

from collections import deque

from PySide6.QtCore import QObject, Signal
from PySide6.QtGui import QUndoCommand, QUndoStack
from superqt.utils import create_worker

from vdub_studio.core.commands import Document, FrameRange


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
        self._controller._run("do", self.cmd)

    def undo(self) -> None:
        self._controller._run("undo", self.cmd)

    def mergeWith(self, other: QUndoCommand) -> bool:
        return isinstance(other, UndoCommandAdapter) and bool(self.cmd.merge_with(other.cmd))


class EditController(QObject):
    """The only place the GUI changes the project: views request, this pushes commands."""

    frames_changed = Signal(int, int)     #: [start, stop) target frames to re-render
    events_changed = Signal()
    params_changed = Signal()
    curves_changed = Signal()
    edit_failed = Signal(str)

    edits_settled = Signal()  #: no edit is queued or running

    def __init__(self, doc: Document, parent: QObject | None = None, *, session=None,
                 background: bool = False) -> None:
        super().__init__(parent)
        self.doc = doc
        self.session = session
        self.background = background and session is not None
        self.stack = QUndoStack(self)
        self._queue: deque = deque()
        self._worker = None

    @property
    def busy(self) -> bool:
        """An edit is being applied or waits in the queue."""
        return self._worker is not None or bool(self._queue)

    def _run(self, action: str, cmd, *, push: bool = False) -> None:
        """Apply (``do``) or revert (``undo``) a command now, or queue it in the background."""
        if not self.background:
            frames = self._do(cmd) if action == "do" else self._undo(cmd)
            self._changed(cmd, frames)
            return
        self._queue.append((action, cmd, push))
        self._next()

    def _next(self) -> None:
        if self._worker is not None or not self._queue:
            if self._worker is None:
                self.edits_settled.emit()
            return
        action, cmd, push = self._queue.popleft()
        fn = self._do if action == "do" else self._undo

        def job():
            try:
                return cmd, push, fn(cmd), ""
            except (ValueError, KeyError) as exc:
                return cmd, push, None, str(exc).strip("'\"")

        self._worker = create_worker(job, _ignore_errors=True)
        self._worker.returned.connect(self._applied)
        self._worker.errored.connect(lambda exc: self.edit_failed.emit(f"edit failed: {exc}"))
        self._worker.finished.connect(self._worker_done)
        self._worker.start()

    def _applied(self, result) -> None:
        cmd, push, frames, error = result
        if error:
            self.edit_failed.emit(error)
            return
        if push:
            self.stack.push(UndoCommandAdapter(cmd, self))
        self._changed(cmd, frames)

    def _worker_done(self) -> None:
        self._worker = None
        self._next()

    def wait(self, timeout_ms: int = 10000) -> None:
        """Block until every queued edit is applied (tests, saving, closing)."""
        from PySide6.QtCore import QCoreApplication, QDeadlineTimer, QThread

        deadline = QDeadlineTimer(timeout_ms)
        while self.busy and not deadline.hasExpired():
            QCoreApplication.processEvents()
            QThread.msleep(1)

    def _do(self, cmd) -> FrameRange:
        # The session applies commands itself so that it drops exactly the previews they touch.
        return self.session.apply(cmd) if self.session is not None else cmd.do(self.doc)

    def _undo(self, cmd) -> FrameRange:
        return self.session.revert(cmd) if self.session is not None else cmd.undo(self.doc)

    def push(self, cmd) -> bool:
        """Do ``cmd`` and record it; False (and ``edit_failed``) when it is refused.

        In the background mode the result comes later (True means "queued").
        """
        if self.background:
            self._run("do", cmd, push=True)
            return True
        try:
            frames = self._do(cmd)
        except (ValueError, KeyError) as exc:
            self.edit_failed.emit(str(exc).strip("'\""))
            return False
        self.stack.push(UndoCommandAdapter(cmd, self))
        self._changed(cmd, frames)
        return True

    def _changed(self, cmd, frames: FrameRange) -> None:
        # Frames first: the preview worker starts rendering while the views redraw.
        if len(frames):
            self.frames_changed.emit(frames.start, frames.stop)
        name = type(cmd).__name__
        if "Event" in name or "Boundary" in name:
            self.events_changed.emit()
        elif "Param" in name:
            self.params_changed.emit()
        else:
            self.curves_changed.emit()
