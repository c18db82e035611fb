"""The QUndoStack adapter around the Qt-free commands of ``core.commands``.

A command is done once before it enters the stack, so a command that rejects
its input (a ``ValueError``) never becomes an undo step; the editor sees the
message instead.
"""

from __future__ import annotations

from PySide6.QtCore import QObject, Signal
from PySide6.QtGui import QUndoCommand, QUndoStack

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
        self._controller._changed(self.cmd, self._controller._do(self.cmd))

    def undo(self) -> None:
        self._controller._changed(self.cmd, self._controller._undo(self.cmd))

    def mergeWith(self, other: QUndoCommand) -> bool:
        return isinstance(other, UndoCommandAdapter) and bool(self.cmd.merge_with(other.cmd))


class EditController(QObject):
    """The only place the GUI changes the project: views request, this pushes commands."""

    frames_changed = Signal(int, int)     #: [start, stop) target frames to re-render
    events_changed = Signal()
    params_changed = Signal()
    curves_changed = Signal()
    edit_failed = Signal(str)

    def __init__(self, doc: Document, parent: QObject | None = None, *, session=None) -> None:
        super().__init__(parent)
        self.doc = doc
        self.session = session
        self.stack = QUndoStack(self)

    def _do(self, cmd) -> FrameRange:
        # The session applies commands itself so that it drops exactly the previews they touch.
        return self.session.apply(cmd) if self.session is not None else cmd.do(self.doc)

    def _undo(self, cmd) -> FrameRange:
        return self.session.revert(cmd) if self.session is not None else cmd.undo(self.doc)

    def push(self, cmd) -> bool:
        """Do ``cmd`` and record it; False (and ``edit_failed``) when it is refused."""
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
