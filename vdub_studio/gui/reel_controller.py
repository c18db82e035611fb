"""A reel in the window: the Shots dock, opening shots, approving them, batches on Ray, the shot's marks.

Why a controller of its own: a reel outlives the shot projects the window
opens one after another, and its batch runs on while the editor moves between
them (opening another shot cancels the old shot's jobs, never the reel's).
It writes ``reel.json`` only through :meth:`~vdub_studio.core.reel.Reel.commit_shot`
(one shot changed, the rest as on disk), the batch's driver the same way, so
neither loses what the other saved. The rules (filters, which shot is next,
what approving does) are Qt-free in :mod:`vdub_studio.pipeline.reel_review`.
"""

from __future__ import annotations

from pathlib import Path

from PySide6.QtCore import QObject, QTimer, Signal
from PySide6.QtGui import QPixmap
from PySide6.QtWidgets import QFileDialog, QMainWindow, QProgressBar

from vdub_studio.core.errors import VdubError
from vdub_studio.core.reel import REEL_FILE, SUFFIX, Reel
from vdub_studio.core.timecode import timecode_to_frame
from vdub_studio.gui import window_layout
from vdub_studio.gui.shots_panel import ShotsPanel
from vdub_studio.gui.workers import background_worker
from vdub_studio.pipeline.jobs import run_reel_batch
from vdub_studio.pipeline.reel_batch import ReelEvent
from vdub_studio.pipeline.reel_review import (make_thumbnail, neighbour, next_to_review, reel_of, review_status,
                                              shot_marks)


def is_reel(folder: str | Path) -> bool:
    """Whether ``folder`` is a reel (a ``NAME.vdubreel`` folder, or any folder holding ``reel.json``)."""
    folder = Path(folder)
    return folder.name == REEL_FILE or (folder / REEL_FILE).is_file() or folder.suffix == SUFFIX


class _EventBridge(QObject):
    """Carries a batch's reports from its worker thread to the GUI thread (queued signal)."""

    event_arrived = Signal(str, str, float, str)   #: (shot, "" for the reel; kind; fraction; message)

    def relay(self, e: ReelEvent) -> None:
        self.event_arrived.emit(e.shot or "", e.kind, float(e.fraction), e.message)


class ReelController:
    """Keeps the window's reel, its Shots dock and its batch."""

    def __init__(self, win: QMainWindow) -> None:   # the editor's MainWindow (which imports this module)
        self.win = win
        self.reel: Reel | None = None
        self.current: str | None = None     #: the open shot of the reel (None: the project is not one)
        self.batch = None                   #: the running (or last) batch job
        self.batch_kind = ""
        self.panel = ShotsPanel()
        self.panel.open_requested.connect(self.open_shot)
        self.panel.approve_requested.connect(self.approve_and_next)
        self.panel.needs_review_requested.connect(self.mark_needs_review)
        self.panel.batch_requested.connect(lambda kind, selected: self.start_batch(
            kind, self.panel.selected_shots() if selected else None))
        self.panel.cancel_requested.connect(self.cancel_batch)
        self.panel.note_edited.connect(self.set_notes)
        self.bridge = _EventBridge()
        self.bridge.event_arrived.connect(self._on_event)
        self.progress_bar = QProgressBar()
        self.progress_bar.setRange(0, 1000)
        self.progress_bar.setMaximumWidth(200)
        self.progress_bar.hide()
        win.statusBar().addPermanentWidget(self.progress_bar)
        self._thumbs = 0          #: id of the latest thumbnail request (an older worker stops)
        self._marks = 0           #: id of the latest cut search for the timeline
        self.events: list[tuple[str, str, float, str]] = []   #: every batch report, for the status and the tests

    # ------------------------------------------------------------- opening
    def open_dialog(self) -> None:
        path = QFileDialog.getExistingDirectory(self.win, "Open reel (a NAME.vdubreel folder)")
        if path:
            self.open(Path(path))

    def open(self, folder: Path, *, open_shot: bool = True) -> bool:
        """Open the reel ``folder`` in the Shots dock and, with ``open_shot``, its first shot to review."""
        win = self.win
        folder = Path(folder)
        if folder.name == REEL_FILE:
            folder = folder.parent
        if self.running() and (self.reel is None or self.reel.folder.resolve() != folder.resolve()):
            win.report_error(f"a batch of the reel {self.reel.name} is running: cancel it before opening another reel")
            return False
        try:
            reel = Reel.load(folder)
        except VdubError as exc:
            win.report_error(str(exc))
            return False
        self.reel = reel
        self.current = None
        self._show_rows()
        self.panel.model.thumbnails.clear()
        self.load_thumbnails()
        dock = win.docks["Shots"]
        dock.show()
        dock.raise_()
        QTimer.singleShot(0, lambda: window_layout.fit_right_tabs(win))   # the Shots tab joined the column
        for act in win.reel_actions:
            act.setEnabled(True)
        win.settings.add_recent(str(folder.resolve()))
        win._rebuild_recent()
        win.statusBar().showMessage(f"reel {reel.name}: {len(reel.shots)} shots", 5000)
        if open_shot:
            first = next_to_review(reel.shots) or neighbour(reel.shots, None, 1)
            if first is not None:
                return self.open_shot(first)
        return True

    def _show_rows(self) -> None:
        reel = self.reel
        timecodes = {s.name: (reel.timecode_of(s.start), reel.timecode_of(s.stop)) for s in reel.shots}
        self.panel.set_reel(reel.name, reel.shots, timecodes)
        self.panel.model.set_current(self.current)

    def reload(self) -> None:
        """Read ``reel.json`` again (a batch recorded an outcome) and update the rows in place."""
        if self.reel is None:
            return
        try:
            self.reel = Reel.load(self.reel.folder)
        except VdubError as exc:
            self.win.statusBar().showMessage(str(exc), 8000)
            return
        self._show_rows()

    def open_shot(self, name: str) -> bool:
        """Open the shot's project (unsaved edits of the open one are asked about first, as for any project)."""
        if self.reel is None:
            return False
        return self.win.projects.open(self.reel.shot_project(name))

    def load_thumbnails(self):
        """Make (or read from the reel's cache) each shot's thumbnail in a worker; they appear as they come."""
        reel = self.reel
        self._thumbs += 1
        rid = self._thumbs

        def make():
            for shot in reel.shots:
                if rid != self._thumbs:
                    return
                try:
                    yield shot.name, str(make_thumbnail(reel, shot))
                except VdubError:
                    continue

        def show(item) -> None:
            if rid == self._thumbs:
                self.panel.model.set_thumbnail(item[0], QPixmap(item[1]))

        if self.win.synchronous:
            for item in make():
                show(item)
            return None
        worker = background_worker(make, _ignore_errors=True)
        worker.yielded.connect(show)
        worker.start()
        return worker

    def stop_workers(self) -> None:
        """The window closes: thumbnail and cut searches stop at their next step."""
        self._thumbs += 1
        self._marks += 1

    # -------------------------------------------------- the open project
    def project_opened(self, session) -> None:
        """A project opened: when it is a shot of a reel, show the reel, the shot's row and its marks."""
        win = self.win
        folder = session.project.folder
        reel_folder = reel_of(folder)
        if reel_folder is not None and (self.reel is None or self.reel.folder.resolve() != reel_folder.resolve()):
            if not self.running():
                self.open(reel_folder, open_shot=False)
        name = session.project.extra.get("reel_shot") or folder.name.removesuffix(".vdub")
        if (reel_folder is None or self.reel is None or self.reel.folder.resolve() != reel_folder.resolve()
                or not any(s.name == name for s in self.reel.shots)):
            self.current = None
            self.panel.model.set_current(None)
            return
        self.current = name
        self.panel.model.set_current(name)
        self.panel.select_shot(name)
        shot = self.reel.shot(name)
        # the rulers read the reel's record timecode, and the timeline shows where the shot sits on it
        win.model.tc_start = timecode_to_frame(self.reel.start_timecode, self.reel.fps) + shot.start
        win.set_time_display(win.settings.time_display)
        win.timeline.set_shot_marks(shot_marks(shot, self.reel))
        self._find_cuts(session, shot)

    def _find_cuts(self, session, shot) -> None:
        """Look for cuts inside the shot's clip in a worker (cached in the shot project); draw them when found."""
        from vdub_studio.pipeline.cuts import project_cuts

        self._marks += 1
        rid, reel, win = self._marks, self.reel, self.win

        def show(cuts) -> None:
            if rid == self._marks and win.session is session and cuts:
                win.timeline.set_shot_marks(shot_marks(shot, reel, cuts=cuts))

        if win.synchronous:
            try:
                show(project_cuts(session.project, "target"))
            except VdubError:
                pass
            return
        worker = background_worker(project_cuts, session.project, "target", _ignore_errors=True)
        worker.returned.connect(show)
        worker.start()

    # ---------------------------------------------------------------- review
    def set_notes(self, name: str, text: str) -> bool:
        """Save a shot's notes to ``reel.json`` (only that shot's notes change; a batch may be running)."""
        if self.reel is None:
            return False
        try:
            self.reel.commit_shot(name, notes=text)
        except (VdubError, KeyError) as exc:
            self.win.report_error(str(exc))
            return False
        self._show_rows()
        self.win.statusBar().showMessage(f"{name}: notes saved" if text else f"{name}: notes cleared", 4000)
        return True

    def approve_and_next(self) -> bool:
        """Approve the open shot (saved to ``reel.json``) and open the next shot that needs review."""
        return self._review("approve", advance=True)

    def mark_needs_review(self) -> bool:
        """Send the open shot back to review (an approved shot, or an analysed one the editor doubts)."""
        return self._review("needs review", advance=False)

    def _review(self, action: str, *, advance: bool) -> bool:
        win = self.win
        if self.reel is None or self.current is None:
            win.statusBar().showMessage("open a shot of a reel first (File > Open reel...)", 5000)
            return False
        name = self.current
        shot = self.reel.shot(name)
        try:
            new = None if action == "approve" and shot.status.value == "approved" else review_status(shot, action)
        except VdubError as exc:
            win.statusBar().showMessage(str(exc), 6000)
            return False
        target = next_to_review(self.reel.shots, name) if advance else None
        if target is not None:
            # the open shot goes: its unsaved edits are saved or discarded first, as for any project
            if not win.may_close_project():
                return False
            if win.controller is not None:
                win.controller.stack.setClean()   # the user has just chosen: don't ask twice
                win.projects.recovered = False
        if new is not None:
            try:
                self.reel.commit_shot(name, status=new)
            except (VdubError, KeyError) as exc:
                win.report_error(str(exc))
                return False
            self._show_rows()
        said = f"{name} {new.value}" if new is not None else f"{name} was approved already"
        if target is None:
            win.statusBar().showMessage(said + ("; no other shot needs review" if advance else ""), 6000)
            return True
        win.statusBar().showMessage(f"{said}; next: {target}", 6000)
        return self.open_shot(target)

    def step_shot(self, step: int) -> bool:
        """Open the next (1) or previous (-1) shot of the reel, skipped shots passed over."""
        if self.reel is None:
            return False
        name = neighbour(self.reel.shots, self.current, step)
        if name is None:
            self.win.statusBar().showMessage("no shot " + ("after" if step > 0 else "before") + " this one", 4000)
            return False
        return self.open_shot(name)

    # ----------------------------------------------------------------- batch
    def running(self) -> bool:
        return self.batch is not None and self.batch.state == "running"

    def start_batch(self, kind: str, shots: list[str] | None = None):
        """Analyse or render ``shots`` (None: all) on Ray as one job; rows follow its reports.

        The job runs the batch's driver (:func:`~vdub_studio.pipeline.reel_batch.analyse_reel`
        or ``render_reel``) in a child process (:func:`~vdub_studio.pipeline.jobs.run_reel_batch`),
        which starts a local Ray runtime and shuts it down when it ends. Cancel
        stops its tasks, that runtime and the child.
        """
        win = self.win
        if self.reel is None:
            return None
        if self.running():
            win.statusBar().showMessage(f"the reel {self.batch_kind} is already running", 4000)
            return self.batch
        if shots is not None and not shots:
            win.statusBar().showMessage("select the shots first (or choose all shots)", 4000)
            return None
        folder, workers, relay = self.reel.folder, int(win.settings.reel_workers), self.bridge.relay

        def fn(progress):
            return run_reel_batch(kind, folder, progress, workers=workers, shots=shots, on_event=relay)

        self.batch_kind = kind
        self.events = []
        self.batch = win.jobs.start(f"reel {kind}", fn, on_done=self._batch_done)
        self.panel.set_running(True)
        self.progress_bar.setValue(0)
        self.progress_bar.setFormat(f"reel {kind} %p %")
        self.progress_bar.show()
        return self.batch

    def cancel_batch(self) -> None:
        if self.running():
            self.batch.cancel()
            self.win.statusBar().showMessage(f"cancelling the reel {self.batch_kind}...", 4000)

    def _on_event(self, shot: str, kind: str, fraction: float, message: str) -> None:
        self.events.append((shot, kind, fraction, message))
        if not shot:   # the reel as a whole
            self.progress_bar.setValue(int(fraction * 1000))
            self.progress_bar.setToolTip(message)
            self.win.statusBar().showMessage(f"reel {self.batch_kind}: {message}", 4000)
            return
        if kind in ("started", "progress"):
            self.panel.model.set_progress(shot, fraction, message if kind == "progress" else "queued")
        else:   # done, failed, kept: the driver has recorded it in reel.json
            self.panel.model.set_progress(shot, None)
            self.reload()

    def _batch_done(self, job) -> None:
        win = self.win
        for name in list(self.panel.model.progress):
            self.panel.model.set_progress(name, None)
        self.panel.set_running(False)
        self.progress_bar.hide()
        self.reload()
        if job.state == "failed":
            win.report_error(f"reel {self.batch_kind}: {job.error}")
            return
        if job.state == "cancelled":
            win.statusBar().showMessage(f"reel {self.batch_kind} cancelled; finished shots are saved", 8000)
            return
        summary = job.result
        failed = f", {len(summary.failed)} failed" if summary.failed else ""
        win.statusBar().showMessage(f"reel {self.batch_kind}: {len(summary.ran)} run, {len(summary.kept)} kept"
                                    f"{failed}", 8000)
        # the open shot was analysed by a worker: show its results, unless the editor has edits of it to keep
        if (self.batch_kind == "analyse" and self.current in summary.ran and win.session is not None
                and not win.dirty and self.current not in summary.failed):
            win.projects.open(self.reel.shot_project(self.current), recover=False)
