"""The main window: menus, toolbar, dock panels, and the views of an open editing session.

The window owns no editing logic: it builds the views for an open session
(:class:`~vdub_studio.pipeline.editing.EditingSession`), connects their
requests to the :class:`EditController`, and keeps the title's dirty flag in
step with the undo stack's clean state. Four controllers do the rest: the
project's lifecycle (:mod:`~vdub_studio.gui.project_controller`), the analysis
and the motion views (:mod:`~vdub_studio.gui.analysis_controller`), the
exports (:mod:`~vdub_studio.gui.export_controller`) and an open reel's Shots
dock and batch (:mod:`~vdub_studio.gui.reel_controller`).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from PySide6.QtCore import Qt, QThreadPool, QTimer, Signal
from PySide6.QtGui import QKeySequence
from PySide6.QtWidgets import (QDockWidget, QFileDialog, QLabel, QMainWindow, QMessageBox, QScrollArea,
                               QWidget)
from superqt.utils import qdebounced

from vdub_studio.core.project import AUTOSAVE_FILE, Project
from vdub_studio.gui.analysis_controller import AnalysisController
from vdub_studio.gui.curves import CurvesPanel
from vdub_studio.gui.dialogs import NewProjectDialog
from vdub_studio.gui.event_list import EventListPanel
from vdub_studio.gui.export_controller import ExportController
from vdub_studio.gui.face_picker import default_face_finder
from vdub_studio.gui.inspector import InspectorPanel
from vdub_studio.gui.jobs import JobsPanel
from vdub_studio.gui.mesh_view import make_mesh_view
from vdub_studio.gui.metrics import MetricsPanel
from vdub_studio.gui.preflight import PreflightPanel
from vdub_studio.gui.project_controller import ProjectController
from vdub_studio.gui.reel_controller import ReelController, is_reel
from vdub_studio.gui.review import PreviewService, ReviewView, Transport
from vdub_studio.gui.session_access import session_alignment, session_audio
from vdub_studio.gui.settings import AppSettings
from vdub_studio.gui.start_panel import StartPanel
from vdub_studio.gui.time_display import start_frame_of
from vdub_studio.gui.timeline import TimelineView, TimeSelectionModel, connect_timeline_edits
from vdub_studio.gui.undo import EditController
from vdub_studio.gui import window_layout
from vdub_studio.gui.window_menus import build_menus
from vdub_studio.gui.window_faces import FaceActions
from vdub_studio.gui.window_status import StatusActions
from vdub_studio.gui.window_transport import TransportActions
from vdub_studio.pipeline.editing import EditingSession
from vdub_studio.pipeline.session import Session
from vdub_studio.pipeline.warmup import warm_up_kernels

APP_NAME = "VDub Studio"
#: How long closing the window waits for background workers to finish (ms).
WORKER_GRACE_MS = 10000


def default_session_factory(project: Project) -> EditingSession:
    """The pipeline's Session for ``project``."""
    return Session(project)


class MainWindow(TransportActions, StatusActions, FaceActions, QMainWindow):
    """The editor's window."""

    project_opened = Signal(str)
    project_saved = Signal(str)

    def __init__(self, settings: AppSettings, *, session_factory: Callable | None = None,
                 synchronous: bool = False, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.settings = settings
        self.session_factory = session_factory or default_session_factory
        self.face_finder = default_face_finder   #: ``rgb -> (k, 4)`` boxes (tests inject their own)
        self.synchronous = synchronous
        self.session: EditingSession | None = None
        self.controller: EditController | None = None
        self.projects = ProjectController(self)
        self.analysis = AnalysisController(self)
        self.exports = ExportController(self)
        self.errors: list[str] = []
        self.resize(1400, 900)
        # Before the event loop runs: the first local re-solve after an edit, or the
        # first preview render, would otherwise load the compiled kernels holding the GIL.
        warm_up_kernels()
        self.setDockOptions(QMainWindow.DockOption.AllowTabbedDocks | QMainWindow.DockOption.AnimatedDocks)

        self.placeholder = StartPanel(settings.recent_projects)
        self.placeholder.new_requested.connect(lambda: self.new_project_dialog())
        self.placeholder.open_requested.connect(lambda: self.open_dialog())
        self.placeholder.recent_requested.connect(lambda p: self.open_project(Path(p)))
        self.setCentralWidget(self.placeholder)
        self.jobs = JobsPanel()
        self.docks: dict[str, QDockWidget] = {}
        for name, area in (("Timeline", Qt.DockWidgetArea.BottomDockWidgetArea),
                           ("Curves", Qt.DockWidgetArea.BottomDockWidgetArea),
                           ("Events", Qt.DockWidgetArea.RightDockWidgetArea),
                           ("Shots", Qt.DockWidgetArea.RightDockWidgetArea),
                           ("Inspector", Qt.DockWidgetArea.RightDockWidgetArea),
                           ("Pre-flight", Qt.DockWidgetArea.RightDockWidgetArea),
                           ("Jobs", Qt.DockWidgetArea.BottomDockWidgetArea),
                           ("Metrics", Qt.DockWidgetArea.RightDockWidgetArea),
                           ("3D", Qt.DockWidgetArea.RightDockWidgetArea)):  # tabbed once shown
            dock = QDockWidget(name, self)
            dock.setObjectName(f"dock_{name.lower().replace('-', '')}")
            dock.setWidget(self.jobs if name == "Jobs" else QLabel("no project"))
            self.addDockWidget(area, dock)
            self.docks[name] = dock
        self._sized = False   # the default layout is applied at the first show unless a saved one fits
        # Tabbed once shown (tabbing before show leaves a stray tab bar on xcb); until
        # then the docks that will be tabs stay hidden so they do not stretch the window.
        for name in ("Curves", "Shots", "Inspector", "Pre-flight", "Jobs", "Metrics", "3D"):
            self.docks[name].hide()

        self.frame_label = QLabel("")
        self.play_label = QLabel("")
        self.play_label.setToolTip("Playback state and speed (Space plays, Playback menu sets the speed)")
        self.audio_label = QLabel("")
        self.verified_label = QLabel("")
        self.verified_label.setToolTip("How many lip events a person has verified (N walks the unverified ones)")
        self.speech_label = QLabel("")
        self.speech_label.setToolTip("How reliable the speech analysis of the dub is")
        self.build_progress()
        self.statusBar().addPermanentWidget(self.verified_label)
        self.statusBar().addPermanentWidget(self.speech_label)
        self.statusBar().addPermanentWidget(self.audio_label)
        self.statusBar().addPermanentWidget(self.play_label)
        self.statusBar().addPermanentWidget(self.frame_label)
        self.jobs.job_progressed.connect(
            lambda name, f, m: self.statusBar().showMessage(f"{name}: {m} {f * 100:.0f} %", 2000))
        self.jobs.job_ended.connect(lambda name, st: self.statusBar().showMessage(f"{name}: {st}", 5000))

        self.reel = ReelController(self)
        self.docks["Shots"].setWidget(self.reel.panel)
        build_menus(self)
        self.autosave_timer = QTimer(self)
        self.autosave_timer.setInterval(max(int(settings.autosave_s), 1) * 1000)
        self.autosave_timer.timeout.connect(self.autosave)
        self.autosave_timer.start()
        self._sized = window_layout.restore_saved(self, settings.window_geometry, settings.window_state)
        self._update_title()

    def showEvent(self, ev) -> None:
        super().showEvent(ev)
        if not self._sized:
            self._sized = True
            QTimer.singleShot(0, self._default_layout)
        else:   # a restored layout's tab bars exist once it is laid out
            QTimer.singleShot(0, lambda: window_layout.tidy_dock_tabs(self))

    def _default_layout(self) -> None:
        """First-run layout: tabbed docks, review area large."""
        window_layout.default_layout(self)

    def reset_layout(self) -> None:
        """View > Reset layout: every dock back in place, at the default sizes."""
        window_layout.default_layout(self)
        window_layout.ensure_viewer_room(self)

    def show_restored(self) -> None:
        """Show the window as it was left: maximised when it was."""
        if self.settings.window_maximised:
            self.showMaximized()
        else:
            self.show()

    def _set_enabled(self, on: bool) -> None:
        """Actions that need an open project (file, transport, timeline, zoom) follow whether one is."""
        for act in (self.act_save, self.act_save_as, self.act_analyse, self.act_export, self.act_tg_import,
                    self.act_tg_export, *self.project_actions):
            act.setEnabled(on)

    def _rebuild_recent(self) -> None:
        self.recent_menu.clear()
        for p in self.settings.recent_projects:
            act = self.recent_menu.addAction(p)
            act.triggered.connect(lambda _=False, path=p: self.open_project(Path(path)))
        self.recent_menu.setEnabled(bool(self.settings.recent_projects))
        if self.session is None:    # the start page is replaced (and deleted) once a project is open
            self.placeholder.set_recent(self.settings.recent_projects)

    # ----------------------------------------------------------- projects
    review: ReviewView | None = None
    timeline: TimelineView | None = None
    transport: Transport | None = None
    model: TimeSelectionModel | None = None

    def ask_recover(self, project: Project) -> bool:
        """Ask whether to restore the autosave of a project that was not closed cleanly."""
        answer = QMessageBox.question(
            self, "Recover unsaved work",
            f"{project.name} has unsaved changes from a session that did not end cleanly. Restore them?")
        return answer == QMessageBox.StandardButton.Yes

    def report_error(self, message: str) -> None:
        """Show a one-line problem without blocking the event loop."""
        self.errors.append(message)
        self.statusBar().showMessage(message, 10000)
        box = QMessageBox(QMessageBox.Icon.Warning, APP_NAME, message, parent=self)
        box.setAttribute(Qt.WidgetAttribute.WA_DeleteOnClose)
        box.open()

    def ask_relink(self, role: str, problem: str) -> Path | None:
        """Ask where a moved or changed media file is now (None: give up)."""
        QMessageBox.warning(self, APP_NAME, f"The {role} of this project: {problem}. Please locate it.")
        path, _ = QFileDialog.getOpenFileName(self, f"Locate the {role}")
        return Path(path) if path else None

    def open_project(self, folder: Path, *, recover: bool | None = None) -> bool:
        """Open ``folder``; offers recovery when an autosave is newer than the last save.

        Unsaved edits of the open project are not dropped silently: the user is
        asked to save or discard them first (Cancel keeps the project open).
        A reel folder opens in the Shots dock, with its first shot to review.
        """
        if is_reel(folder):
            return self.reel.open(Path(folder))
        return self.projects.open(folder, recover=recover)

    def create_project(self, folder: Path, target: Path, dubber: Path | None, *, dub_audio: Path | None = None,
                       script: str | None = None) -> bool:
        """Create a new project folder and open it (after asking about unsaved edits)."""
        return self.projects.create(folder, target, dubber, dub_audio=dub_audio, script=script)

    def may_close_project(self) -> bool:
        """Whether the open project may go: nothing unsaved, or the user chose Save or Discard."""
        return self.projects.may_close()

    def set_session(self, session: EditingSession) -> None:
        """Build every view for ``session`` (replacing the previous one)."""
        self._teardown()
        self.session = session
        self.model = TimeSelectionModel(session.timebase, self)
        self.controller = EditController(session.document, self, session=session, background=not self.synchronous)
        self.controller.stack.cleanChanged.connect(self._clean_changed)
        self.controller.edit_failed.connect(lambda m: self.statusBar().showMessage(m, 6000))
        self.preview = PreviewService(session, neighbours=self.settings.preview_neighbours,
                                      synchronous=self.synchronous, parent=self)
        self.preview.render_failed.connect(lambda m: self.statusBar().showMessage(m, 6000))
        self.controller.frames_changed.connect(self.preview.invalidate)
        self.review = ReviewView(session, self.preview, self.model)
        self.setCentralWidget(self.review)
        audio, rate = self._session_audio(session)
        words, phones = session_alignment(session)
        self.timeline = TimelineView(self.model, session.document, audio=audio, rate=rate, words=words,
                                     phones=phones, max_hz=self.settings.spectrogram_max_hz,
                                     context_s=self.settings.boundary_context_s, synchronous=self.synchronous)
        connect_timeline_edits(self.timeline, self.controller)
        self.transport = Transport(self.model, audio=audio, rate=rate, audio_enabled=self.settings.audio_enabled,
                                   parent=self)
        self.timeline.play_range_requested.connect(self.transport.play_range)
        self.timeline.status_message.connect(lambda m: self.statusBar().showMessage(m, 5000))
        self.model.tc_start = self._start_timecode(session)
        self.transport.playing_changed.connect(lambda _on: self._show_play_state())
        self.transport.speed_changed.connect(lambda _s: self._show_play_state())
        self._show_play_state()
        self.audio_label.setText("sound: on (the picture follows the sound card)" if self.transport.audio.available
                                 else "sound: off (no output device; playback runs silently)")
        note = session.summary.get("speech_message", "")
        self.speech_label.setText(f"speech: {note}" if note else "")
        self.curves = CurvesPanel(session, self.controller, self.model)
        self.inspector = InspectorPanel(self.controller, model=self.model)
        inspector_scroll = QScrollArea()   # a long form scrolls instead of widening the dock column
        inspector_scroll.setWidget(self.inspector)
        inspector_scroll.setWidgetResizable(True)
        inspector_scroll.setHorizontalScrollBarPolicy(Qt.ScrollBarPolicy.ScrollBarAlwaysOff)
        self.preflight = PreflightPanel()
        self.preflight.update_from(session)
        self.preflight.face_chosen.connect(self.choose_face)
        self._last_faces = self._face_choices()
        self._face_worker = None
        self.scan_faces()
        self.metrics = MetricsPanel()
        self.metrics.set_available(session.analysed)   # the figures compare the analysed composite
        self.metrics.compute_requested.connect(self.compute_metrics)
        self.mesh_view = make_mesh_view(session, self.model, prefer_vtk=self.settings.vtk_3d)
        self.event_list = EventListPanel(self.controller, self.model)
        self.event_list.message.connect(lambda m: self.statusBar().showMessage(m, 6000))
        self.controller.events_changed.connect(self._show_verified)
        self._show_verified()
        for name, widget in (("Timeline", self.timeline), ("Events", self.event_list), ("Curves", self.curves),
                             ("Inspector", inspector_scroll), ("Pre-flight", self.preflight),
                             ("Metrics", self.metrics), ("3D", self.mesh_view)):
            old = self.docks[name].widget()
            self.docks[name].setWidget(widget)
            if old is not None:
                old.deleteLater()
        self.edit_menu.clear()
        undo = self.controller.stack.createUndoAction(self, "&Undo")
        undo.setShortcut(QKeySequence.StandardKey.Undo)
        redo = self.controller.stack.createRedoAction(self, "&Redo")
        redo.setShortcuts([QKeySequence("Ctrl+Shift+Z"), QKeySequence("Ctrl+Y")])  # both habits
        self.undo_action, self.redo_action = undo, redo
        self.edit_menu.addAction(undo)
        self.edit_menu.addAction(redo)
        self.model.playhead_moved.connect(self._show_frame)
        self._last_offset = session.project.params.dubber_offset_s
        self._last_source = session.project.params.motion_source
        self.controller.params_changed.connect(self._params_changed)
        self.controller.faces_changed.connect(self._faces_changed)
        self.controller.consent_changed.connect(lambda: self.preflight.update_from(session))
        self._refresh_motion_later = qdebounced(self.refresh_motion, 300)
        # after the motion update of an edit (not the model change: the motion would still be the old one)
        self.controller.motion_refreshed.connect(self._refresh_motion_later)
        self.refresh_motion()
        self._set_enabled(True)
        self._update_title()
        self.set_time_display(self.settings.time_display)
        self.preview.request(0)
        self.timeline.setFocus()
        self.reel.project_opened(session)   # a reel's shot: its row, the reel's timecode, its in and out
        # the new views' size hints must not squeeze the picture: now, and after the layout settled
        window_layout.ensure_viewer_room(self)
        QTimer.singleShot(0, lambda: window_layout.ensure_viewer_room(self))

    @staticmethod
    def _start_timecode(session: EditingSession) -> int:
        """The target clip's start timecode as a frame count (0 when it has none)."""
        try:
            return start_frame_of(session.project.target_path())
        except (OSError, ValueError):
            return 0

    def _teardown(self) -> None:
        if self.session is None:
            return
        # the old project's analysis or export must not run on; the reel's batch is not the project's
        self.jobs.cancel_all(keep=[self.reel.batch])
        self.analysis.reset()
        self.controller.wait()
        if self.transport is not None:
            self.transport.pause()
        self.preview.wait()
        if self._face_worker is not None:
            self._face_worker.quit()
        self.mesh_view.close_view()
        self.session.close()
        self.session = None

    def refresh_motion(self):
        """Fetch curves, alignment and meshes from the pipeline in a worker (latest request wins)."""
        return self.analysis.refresh_motion()

    def _session_audio(self, session):
        """The dub on the target clock; a problem reading it is said, and the audio tiers stay empty."""
        problems: list[str] = []
        audio, rate = session_audio(session, problems=problems)
        for message in problems:
            self.statusBar().showMessage(f"the dub audio could not be read: {message}", 10000)
        return audio, rate

    def reload_audio(self) -> None:
        """Re-place the dub on the target timeline (after analysis or an offset edit)."""
        audio, rate = self._session_audio(self.session)
        self.timeline.set_audio(audio, rate, max_hz=self.settings.spectrogram_max_hz)
        self.timeline._request_spectrogram()
        self.transport.pause()
        self.transport.audio = type(self.transport.audio)(audio, rate, enabled=self.settings.audio_enabled)
        words, phones = session_alignment(self.session)
        if words or phones:
            self.timeline.set_alignment(words, phones)

    def _params_changed(self) -> None:
        if self.session is None:   # a spin box committing its value while the window closes
            return
        offset = self.session.project.params.dubber_offset_s
        if offset != self._last_offset:
            self._last_offset = offset
            self.reload_audio()
            if self.session.analysed:
                # the detected closures sit on the dub's phones: re-place them with the audio
                self.statusBar().showMessage("dubber offset changed: re-detecting the lip events", 6000)
                self.analyse(restart=True)
        source = self.session.project.params.motion_source
        if source != self._last_source:
            self._last_source = source
            if self.session.analysed:
                # each source detects its own closures (the dubber's lips, or the stem's acoustics)
                self.statusBar().showMessage(f"mouth moved by {source}: re-detecting the lip events", 6000)
                self.analyse(restart=True)

    # -------------------------------------------------------------- state
    @property
    def dirty(self) -> bool:
        """Unsaved edits exist (or recovered work has not been saved yet)."""
        return self.projects.dirty

    @property
    def _recovered(self) -> bool:
        return self.projects.recovered

    def _clean_changed(self, _clean: bool) -> None:
        self._update_title()

    def _update_title(self) -> None:
        name = self.session.project.name if self.session is not None else "no project"
        self.setWindowTitle(f"{name}[*] - {APP_NAME}")
        self.setWindowModified(self.dirty)

    def save(self) -> bool:
        """Write the project (atomically) and mark the stack clean."""
        return self.projects.save()

    def save_as(self, folder: Path) -> bool:
        """Save a copy under ``folder`` and continue editing it."""
        return self.projects.save_as(folder)

    def autosave(self) -> bool:
        """Write ``autosave.json`` when there are unsaved edits."""
        return self.projects.autosave()

    # --------------------------------------------------------------- jobs
    @property
    def _analysis_job(self):
        return self.analysis.job

    def analyse(self, *, restart: bool = False):
        """Run the analysis as a job (:meth:`AnalysisController.analyse`)."""
        return self.analysis.analyse(restart=restart)

    def compute_metrics(self):
        """Compute the quality figures of the current state as a job (it re-tracks the composite)."""
        return self.analysis.compute_metrics()

    def export_formats(self) -> set[str]:
        """Formats the open session can write (TextGrid is written by the editor itself)."""
        return self.exports.formats()

    def start_export(self, out: Path, fmt: str, *, frame_range: tuple[int, int] | None = None,
                     crf: int | None = None, burn_in: bool = False, provenance: bool = True):
        """Export as a job (:meth:`ExportController.start`)."""
        return self.exports.start(out, fmt, frame_range=frame_range, crf=crf, burn_in=burn_in,
                                  provenance=provenance)

    # ------------------------------------------------------------ dialogs
    def new_project_dialog(self) -> None:
        dlg = NewProjectDialog(self)
        if dlg.exec():
            folder, target, dubber, audio, script = dlg.values()
            self.create_project(folder, target, dubber, dub_audio=audio, script=script)

    def open_reel_dialog(self) -> None:
        self.reel.open_dialog()

    def open_dialog(self) -> None:
        path = QFileDialog.getExistingDirectory(self, "Open project (a NAME.vdub folder)")
        if path:
            self.open_project(Path(path))

    def save_as_dialog(self) -> None:
        path, _ = QFileDialog.getSaveFileName(self, "Save project as", "", "VDub project (*.vdub)")
        if path:
            self.save_as(Path(path if path.endswith(".vdub") else path + ".vdub"))

    def export_dialog(self) -> None:
        self.exports.dialog()

    def import_textgrid_dialog(self) -> None:
        path, _ = QFileDialog.getOpenFileName(self, "Import TextGrid", "", "TextGrid (*.TextGrid *.textgrid)")
        if path:
            self.import_textgrid(Path(path))

    def import_textgrid(self, path: Path) -> bool:
        """Replace the events (one undo step) and show the TextGrid's word and phone tiers."""
        return self.exports.import_textgrid(path)

    def export_textgrid_dialog(self) -> None:
        path, _ = QFileDialog.getSaveFileName(self, "Export TextGrid", f"{self.session.project.name}.TextGrid",
                                              "TextGrid (*.TextGrid)")
        if path:
            self.start_export(Path(path), "textgrid")

    # ------------------------------------------------------------ closing
    def closeEvent(self, ev) -> None:
        exports = [j for j in self.jobs.running() if j.name.startswith("export") or j is self.reel.batch]
        if exports and not self.confirm_stop_jobs(exports):
            ev.ignore()
            return
        if self.dirty and not self.confirm_discard():
            ev.ignore()
            return
        self.jobs.cancel_all()
        self.reel.stop_workers()
        self.settings.window_geometry = bytes(self.saveGeometry().data())
        self.settings.window_state = bytes(self.saveState().data())
        self.settings.window_maximised = self.isMaximized()
        self._teardown()
        # Workers still running (a face search, a spectrogram) finish before the
        # window goes: a worker that outlives the interpreter's shutdown raises.
        QThreadPool.globalInstance().waitForDone(WORKER_GRACE_MS)
        ev.accept()

    def confirm_stop_jobs(self, jobs) -> bool:
        """Ask before closing while an export runs (closing cancels it; the partial file is removed)."""
        names = ", ".join(j.name for j in jobs)
        answer = QMessageBox.question(self, APP_NAME, f"{names} is still running. Cancel it and close?",
                                      QMessageBox.StandardButton.Yes | QMessageBox.StandardButton.No)
        return answer == QMessageBox.StandardButton.Yes

    def confirm_discard(self) -> bool:
        """Ask before closing a project with unsaved edits (Cancel: they stay, and in the autosave)."""
        self.autosave()
        name = self.session.project.name if self.session is not None else "the project"
        answer = QMessageBox.question(self, APP_NAME, f"Save the changes to {name} before closing it?",
                                      QMessageBox.StandardButton.Save | QMessageBox.StandardButton.Discard
                                      | QMessageBox.StandardButton.Cancel)
        if answer == QMessageBox.StandardButton.Save:
            return self.save()
        if answer == QMessageBox.StandardButton.Discard:
            (self.session.project.folder / AUTOSAVE_FILE).unlink(missing_ok=True)
            return True
        return False
