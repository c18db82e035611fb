"""Progress and endings in the window: the analysis's bar and "analysing..." over the tiers, the export's notice.

A new project has nothing to show in its tiers until the analysis ends;
saying so (with how far it is) keeps the editor from wondering whether
anything is happening.
"""

from __future__ import annotations

from pathlib import Path

from PySide6.QtCore import Qt, QUrl
from PySide6.QtGui import QDesktopServices
from PySide6.QtWidgets import QMessageBox, QProgressBar


class StatusActions:
    """Progress of the running analysis; mixed into :class:`MainWindow`."""

    def build_progress(self) -> None:
        self.progress_bar = QProgressBar()
        self.progress_bar.setRange(0, 100)
        self.progress_bar.setMaximumWidth(180)
        self.progress_bar.setFormat("analysing %p %")
        self.progress_bar.hide()
        self.statusBar().addPermanentWidget(self.progress_bar)

    def show_analysis_progress(self, job) -> None:
        """Follow ``job`` in the status bar and over the timeline's tiers until it ends."""
        session = self.session

        def step(fraction: float, message: str) -> None:
            if self.session is not session:
                return
            self.progress_bar.setValue(int(round(fraction * 100)))
            self.progress_bar.setToolTip(message)
            if self.timeline is not None:
                self.timeline.set_busy(f"analysing... {fraction * 100:.0f} %" + (f"  ({message})" if message else ""))

        def ended(state: str) -> None:
            self.progress_bar.hide()
            if self.session is session and self.timeline is not None:
                self.timeline.set_busy("")

        self.progress_bar.setValue(0)
        self.progress_bar.show()
        if self.timeline is not None:
            self.timeline.set_busy("analysing...")
        job.progressed.connect(step)
        job.state_changed.connect(lambda st: st != "running" and ended(st))
        if job.state != "running":
            ended(job.state)

    # ------------------------------------------------------------ exports
    def export_ranges(self) -> dict:
        """The in/out marks and the selected span as target frames ``(start, stop)`` for the export dialog."""
        if self.model is None:
            return {}
        tb = self.model.timebase
        out = {}
        marks = self.model.marked_range()
        a, b = self.model.selection
        for key, rng in (("in_out", marks), ("selection", (a, b) if b > a else None)):
            if rng is not None:
                start = tb.frame_at(rng[0] + 1e-6)
                stop = min(tb.frame_at(rng[1] - 1e-6) + 1, tb.n_frames)
                out[key] = (start, stop) if stop > start else None
        return out

    def _export_ended(self, job, out: Path) -> None:
        """A finished export says so, with "Show in folder"; a failed one says why."""
        if job.state == "failed":
            self.report_error(job.error)
            return
        if job.state != "done":
            return
        box = QMessageBox(QMessageBox.Icon.Information, "Export finished", f"Done: {Path(out).name}", parent=self)
        box.setInformativeText(str(out))
        show = box.addButton("Show in folder", QMessageBox.ButtonRole.ActionRole)
        box.addButton(QMessageBox.StandardButton.Close)
        box.setAttribute(Qt.WidgetAttribute.WA_DeleteOnClose)
        show.clicked.connect(lambda: self.show_in_folder(Path(out)))
        self.export_notice = box
        self.statusBar().showMessage(f"export done: {out}", 10000)
        box.open()

    def show_in_folder(self, path: Path) -> bool:
        """Open the folder holding ``path`` in the desktop's file manager."""
        folder = path if path.is_dir() else path.parent
        return QDesktopServices.openUrl(QUrl.fromLocalFile(str(folder)))
