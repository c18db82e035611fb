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
from dataclasses import dataclass, field
from typing import Any

from PySide6.QtCore import QObject, Signal
from PySide6.QtGui import QUndoCommand, QUndoStack

from vdub_studio.core.commands import Document, FrameRange, SetParamCommand
from vdub_studio.gui.workers import background_worker
from vdub_studio.pipeline.editing import EditingSession

#: Method parameters the renderer reads per frame: a change re-renders, the motion stays.
RENDER_ONLY_PARAMS = ("interior_mode",)


@dataclass
class SetTeethFrameCommand:
    """Choose the target frame the teeth proxies are built from (None: automatic).

    Qt-free like the commands of ``core.commands``; it changes
    ``project.extra["teeth_frame"]`` and touches every frame.
    """

    frame: int | None
    _old: Any = field(default=None, repr=False)
    id = 40
    text = "Set teeth frame"

    def do(self, doc: Document) -> FrameRange:
        if self.frame is not None and not 0 <= int(self.frame) < doc.timebase.n_frames:
            raise ValueError(f"teeth frame {self.frame} is outside the shot (0..{doc.timebase.n_frames - 1})")
        self._old = doc.project.extra.get("teeth_frame")
        doc.project.extra["teeth_frame"] = None if self.frame is None else int(self.frame)
        return doc.all_frames()

    def undo(self, doc: Document) -> FrameRange:
        doc.project.extra["teeth_frame"] = self._old
        return doc.all_frames()

    def merge_with(self, other: Any) -> bool:
        return False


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
    """The only place the GUI changes the project: views request, this pushes commands."""

    frames_changed = Signal(int, int)     #: [start, stop) target frames to re-render
    events_changed = Signal()
    params_changed = Signal()
    curves_changed = Signal()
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
        self._queue: deque = deque()   # (params_before, changed, command) refreshes waiting
        self._worker = None

    @property
    def busy(self) -> bool:
        """A motion update is running or waits in the queue."""
        return self._worker is not None or bool(self._queue)

    # ------------------------------------------------------------ model
    def _edit(self, cmd, undo: bool):
        """Change the model now (GUI thread); returns (params_before, changed)."""
        if self.session is not None:
            return self.session.edit(cmd, undo=undo)
        before = self.doc.project.params   # a bare document (views tested alone): the edit is all there is
        return before, (cmd.undo(self.doc) if undo else cmd.do(self.doc))

    def _refresh(self, before, changed: FrameRange, cmd) -> FrameRange:
        """The slow part (worker): the motion update, or only the interior for a teeth frame."""
        s = self.session
        if s is None:
            return changed
        if isinstance(cmd, SetTeethFrameCommand):
            s.invalidate_interior()
            return changed
        if isinstance(cmd, SetParamCommand) and cmd.name in RENDER_ONLY_PARAMS:
            s.invalidate(changed)     # the renderer reads it per frame: no motion update
            return changed
        return s.refresh(before, changed)

    def _run(self, cmd, *, undo: bool, push: bool = False) -> bool:
        try:
            before, changed = self._edit(cmd, undo)
        except (ValueError, KeyError) as exc:
            self.edit_failed.emit(str(exc).strip("'\""))
            return False
        if push:
            self.stack.push(UndoCommandAdapter(cmd, self))
        self._model_changed(cmd)          # the views show the edit at once
        if not self.background:
            self._refreshed((self._refresh(before, changed, cmd), ""))
            return True
        teeth = isinstance(cmd, SetTeethFrameCommand)
        if self._queue and not teeth and not isinstance(self._queue[-1][2], SetTeethFrameCommand):
            # merge with the refresh still waiting: its (earlier) parameters, the union of the frames
            b0, c0, _k0 = self._queue.pop()
            self._queue.append((b0, c0.union(changed), cmd))
        else:
            self._queue.append((before, changed, cmd))
        self._next()
        return True

    def _next(self) -> None:
        if self._worker is not None:
            return
        if not self._queue:
            self.edits_settled.emit()
            return
        before, changed, cmd = self._queue.popleft()

        def job():
            try:
                return self._refresh(before, changed, cmd), ""
            except (ValueError, KeyError) as exc:
                return changed, str(exc).strip("'\"")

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

    def _model_changed(self, cmd) -> None:
        name = type(cmd).__name__
        if "Event" in name or "Boundary" in name:
            self.events_changed.emit()
        elif "Param" in name or "Teeth" in name or "Face" in name:
            self.params_changed.emit()
        else:
            self.curves_changed.emit()
