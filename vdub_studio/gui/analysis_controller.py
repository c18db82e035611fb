"""The analysis in the window: run it as a job, apply its detections as one undo step, refresh the views.

Why a controller of its own: the analysis is the one long job whose result
changes the document (the detected events) and every view (curves, tiers,
meshes, pre-flight), and whose restarts (a face pick, a new offset) must never
run two analyses of one project at once. The computing runs in the pipeline
(in a child process by default, :mod:`vdub_studio.pipeline.jobs`); this only
schedules, hands over and refreshes.
"""

from __future__ import annotations

from PySide6.QtCore import QTimer
from PySide6.QtWidgets import QMainWindow

from vdub_studio.core.commands import ReplaceEventsCommand
from vdub_studio.gui.workers import background_worker
from vdub_studio.pipeline.editing import EditingSession, MotionView, detections_to_apply
from vdub_studio.pipeline.jobs import run_in_process


class AnalysisController:
    """Runs the window's analysis and metrics jobs and keeps the motion views current."""

    def __init__(self, win: QMainWindow) -> None:   # the editor's MainWindow (which imports this module)
        self.win = win
        self.job = None             #: the running (or last) analysis job
        self.again = False          #: start another analysis when this one has ended
        self.motion_request = 0     #: id of the latest motion-view request (older ones are dropped)

    def reset(self) -> None:
        """Forget the project that goes (its jobs were cancelled)."""
        self.again = False

    def analyse(self, *, restart: bool = False):
        """Run the analysis as a job; apply its detections and refresh the views when it ends.

        One analysis runs per project at a time: asking again while it runs does
        nothing (Ctrl+R pressed twice), unless ``restart`` (the face choice
        changed), which cancels it and starts a new one as soon as it has ended.
        The detected events are merged with the events of that moment and
        applied as one undo step; nothing is saved.
        """
        win = self.win
        if win.session is None:
            return None
        session = win.session
        running = self.job
        if running is not None and running.state == "running":
            if restart:
                self.again = True
                running.cancel()
            else:
                win.statusBar().showMessage("the analysis is already running", 4000)
            return running

        def done(job) -> None:
            if win.session is not session:
                return   # the project was closed meanwhile: its job was cancelled
            if job.state == "failed":
                win.report_error(job.error)
            if job.state == "done":
                self.apply_detections(session, job.result)
            note = session.summary.get("speech_message", "")
            win.speech_label.setText(f"speech: {note}" if note else "")
            # each view update in its own turn of the event loop: together they would
            # hold it for tens of milliseconds
            steps = [win.reload_audio, lambda: win.preflight.update_from(session), win.inspector.refresh,
                     lambda: win.metrics.set_available(session.analysed),
                     win.timeline.refresh_events,
                     self.refresh_motion, lambda: win.preview.invalidate(0, session.timebase.n_frames)]
            if self.again:
                self.again = False
                steps.append(self.analyse)
            self.run_steps(session, steps)

        doc, key = session.project.snapshot(), session.motion_key()   # what the analysis starts from
        if win.settings.jobs_in_process:
            folder, unsaved = session.project.folder, win.dirty

            def fn(p):
                handoff = run_in_process("analyse", folder, doc, p.sub(0.0, 0.9), unsaved=unsaved)
                return session.adopt_analysis(handoff, key, p.sub(0.9, 1.0, "taking the results over"))
        else:
            def fn(p):
                return session.analyse(p, apply_events=False, doc=doc)
        self.job = win.jobs.start("analysis", fn, on_done=done)
        win.show_analysis_progress(self.job)
        return self.job

    def run_steps(self, session: EditingSession, steps) -> None:
        """Run ``steps`` one per event-loop turn while ``session`` stays open (all at once when synchronous)."""
        win = self.win
        if win.synchronous:
            for step in steps:
                step()
            return

        def next_step() -> None:
            if win.session is not session or not steps:
                return
            steps.pop(0)()
            if steps:
                QTimer.singleShot(0, next_step)

        QTimer.singleShot(0, next_step)

    def apply_detections(self, session: EditingSession, detected) -> None:
        """Merge the analysis's detections with the current events: one undoable command (none if nothing changes)."""
        if self.win.controller is None:
            return
        merged = detections_to_apply(session.project, detected)
        if merged is not None:
            self.win.controller.push(ReplaceEventsCommand(merged, text=f"Detect lip events ({len(detected)})"))

    def metrics_fn(self):
        """How to compute the quality figures for the open session (None: no project)."""
        win = self.win
        session = win.session
        if session is None:
            return None
        doc = session.project.snapshot()   # the figures of the document as it is now
        if win.settings.jobs_in_process:
            folder, unsaved = session.project.folder, win.dirty
            return lambda p: run_in_process("metrics", folder, doc, p, unsaved=unsaved)
        return lambda p: session.metrics(p, doc=doc)

    def compute_metrics(self):
        """Compute the quality figures of the current state as a job (it re-tracks the composite)."""
        win = self.win
        fn = self.metrics_fn()
        if fn is None:
            return None
        return win.jobs.start("metrics", fn,
                              on_done=lambda j: win.metrics.show_metrics(j.result or {}) if j.state == "done"
                              else win.report_error(j.error or j.state))

    def refresh_motion(self):
        """Fetch what the views show of the motion in a worker (latest request wins; at once when synchronous)."""
        win = self.win
        session = win.session
        if session is None:
            return None
        self.motion_request += 1
        rid = self.motion_request
        if win.synchronous:
            self._motion_ready(session, rid, session.motion_view())
            return None
        worker = background_worker(session.motion_view, _ignore_errors=True)
        worker.returned.connect(lambda view, s=session: self._motion_ready(s, rid, view))
        worker.errored.connect(lambda exc: win.statusBar().showMessage(f"curves not available: {exc}", 6000))
        worker.start()
        return worker

    def _motion_ready(self, session: EditingSession, rid: int, view: MotionView | None) -> None:
        win = self.win
        if view is None or session is not win.session or rid != self.motion_request:
            return  # nothing yet, or stale: a newer request is on its way
        win.review.mask_weights = view.mask
        win.review._refresh()
        win.curves.set_tables(view.tables)
        if view.words or view.phones:
            win.timeline.set_alignment(view.words, view.phones)
        win.mesh_view.set_geometry(view.geometry)
