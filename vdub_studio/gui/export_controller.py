"""Exports from the window: video and data through the session (in a child process by default), TextGrids here.

Why a controller of its own: an export is a job that must never touch what it
reads, may run while the user keeps editing, and ends with a notice; the
window only asks for it (menu, dialog) and shows its end.
"""

from __future__ import annotations

from pathlib import Path

from PySide6.QtWidgets import QMainWindow

from vdub_studio.core.errors import VdubError
from vdub_studio.gui.export_dialog import ExportDialog
from vdub_studio.gui.session_access import session_alignment
from vdub_studio.gui.timeline.textgrid_actions import export_textgrid, import_textgrid
from vdub_studio.pipeline.jobs import ExportRequest, run_in_process


class ExportController:
    """Starts the window's exports and TextGrid imports."""

    def __init__(self, win: QMainWindow) -> None:   # the editor's MainWindow (which imports this module)
        self.win = win

    def formats(self) -> set[str]:
        """Formats the open session can write (TextGrid is written by the editor itself)."""
        return set(self.win.session.export_formats()) | {"textgrid"}

    def start(self, out: Path, fmt: str, *, frame_range: tuple[int, int] | None = None,
              crf: int | None = None, burn_in: bool = False, provenance: bool = True):
        """Export as a job (TextGrid is written here, every video format by the session).

        ``frame_range`` limits a video to target frames ``[start, stop)``;
        ``crf`` sets an MP4's quality; ``burn_in`` draws the timecode on each frame. A finished export says so, with a
        button that shows the file in its folder. A video is signed with its
        content credentials unless ``provenance`` is False (docs/provenance.md).
        """
        win = self.win
        if win.session is None:
            return None
        session = win.session
        if fmt == "textgrid":
            words, phones = session_alignment(session)
            return win.jobs.start("export TextGrid", lambda p: export_textgrid(
                out, session.project.events, words, phones, session.timebase.duration, p),
                on_done=lambda j: win._export_ended(j, out))
        request = ExportRequest(str(out), fmt, frame_range, crf, burn_in, provenance)
        doc = session.project.snapshot()   # the export writes the document as it is now, whatever is edited later
        if win.settings.jobs_in_process:
            folder, unsaved = session.project.folder, win.dirty

            def fn(p):
                return run_in_process("export", folder, doc, p, unsaved=unsaved, request=request)
        else:
            def fn(p):
                return session.export(out, fmt, p, frame_range=frame_range, crf=crf, burn_in=burn_in,
                                      provenance=provenance, doc=doc)
        return win.jobs.start(f"export {fmt}", fn, on_done=lambda j: win._export_ended(j, out))

    def dialog(self) -> None:
        """File > Export: the dialog, then the export it chose."""
        win = self.win
        if win.session is None:
            return
        dlg = ExportDialog(win.session.project.folder.parent, win.session.project.name, win,
                           available=self.formats(), ranges=win.export_ranges())
        if dlg.exec():
            self.start(*dlg.chosen(), **dlg.options(), provenance=dlg.provenance())

    def import_textgrid(self, path: Path) -> bool:
        """Replace the events (one undo step) and show the TextGrid's word and phone tiers."""
        win = self.win
        try:
            words, phones = import_textgrid(path, win.controller)
        except VdubError as exc:
            win.report_error(str(exc))
            return False
        if words or phones:
            win.timeline.set_alignment(words, phones)
        return True
