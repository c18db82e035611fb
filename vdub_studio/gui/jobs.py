"""The jobs panel: every long task (analysis, export) with progress and cancel.

A job is plain Python that receives a :class:`~vdub_studio.core.progress.Progress`
(Orange3's task contract): it reports progress and is interrupted through the
progress object's cancel event, which makes its next ``update`` raise
``Cancelled``. It runs in a superqt worker; results arrive on the main thread.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from PySide6.QtCore import QObject, Signal
from PySide6.QtWidgets import QHBoxLayout, QLabel, QProgressBar, QPushButton, QVBoxLayout, QWidget

from vdub_studio.core.errors import Cancelled
from vdub_studio.core.progress import Progress
from vdub_studio.gui.workers import background_worker


class _Bridge(QObject):
    """Carries progress from the worker thread to the GUI thread (queued signal)."""

    progressed = Signal(float, str)


class Job(QObject):
    """One running task; ``state`` is running, done, failed or cancelled."""

    progressed = Signal(float, str)
    state_changed = Signal(str)

    def __init__(self, name: str, fn: Callable[[Progress], object], parent: QObject | None = None) -> None:
        super().__init__(parent)
        self.name, self.state, self.message, self.fraction = name, "running", "", 0.0
        self.result: object = None
        self.error = ""
        self.cancel_requested_at: float | None = None
        self.ended_at: float | None = None
        self._bridge = _Bridge()
        self._bridge.progressed.connect(self._on_progress)
        self.progress = Progress(callback=self._bridge.progressed.emit)
        self.worker = background_worker(fn, self.progress, _ignore_errors=True)
        self.worker.returned.connect(self._on_returned)
        self.worker.errored.connect(self._on_errored)
        self.worker.finished.connect(self._on_finished)

    def start(self) -> None:
        self.worker.start()

    def cancel(self) -> None:
        """Ask the task to stop at its next progress update."""
        if self.state == "running":
            self.cancel_requested_at = time.perf_counter()
            self.progress.cancel()

    def _on_progress(self, fraction: float, message: str) -> None:
        self.fraction, self.message = fraction, message
        self.progressed.emit(fraction, message)

    def _on_returned(self, result: object) -> None:
        self.result = result
        self._set("done")

    def _on_errored(self, exc: BaseException) -> None:
        if isinstance(exc, Cancelled):
            self._set("cancelled")
        else:
            self.error = str(exc) or type(exc).__name__
            self._set("failed")

    def _on_finished(self) -> None:
        self.ended_at = time.perf_counter()
        if self.state == "running":
            self._set("cancelled" if self.progress.cancelled else "done")

    def _set(self, state: str) -> None:
        self.state = state
        self.state_changed.emit(state)


class JobRow(QWidget):
    """Name, progress bar, message and a cancel button for one job."""

    def __init__(self, job: Job, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.job = job
        self.label = QLabel(job.name)
        self.bar = QProgressBar()
        self.bar.setRange(0, 1000)
        self.status = QLabel("running")
        self.cancel_button = QPushButton("Cancel")
        self.cancel_button.clicked.connect(job.cancel)
        lay = QHBoxLayout(self)
        lay.setContentsMargins(2, 2, 2, 2)
        for w in (self.label, self.bar, self.status, self.cancel_button):
            lay.addWidget(w)
        job.progressed.connect(lambda f, m: (self.bar.setValue(int(f * 1000)), self.status.setText(m)))
        job.state_changed.connect(self._state)

    def _state(self, state: str) -> None:
        self.status.setText(self.job.error if state == "failed" else state)
        self.cancel_button.setEnabled(False)
        if state == "done":
            self.bar.setValue(1000)


class JobsPanel(QWidget):
    """List of jobs; new ones on top."""

    job_started = Signal(str)
    job_ended = Signal(str, str)  #: (name, state)
    job_progressed = Signal(str, float, str)

    #: Finished jobs kept on the list (older ones leave it; the newest stay for their messages).
    KEEP_FINISHED = 5

    def __init__(self, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.jobs: list[Job] = []
        self.rows: list[JobRow] = []
        self.layout_ = QVBoxLayout(self)
        self.clear_button = QPushButton("Clear finished")
        self.clear_button.setToolTip("Remove the jobs that have ended from the list")
        self.clear_button.clicked.connect(lambda: self.clear_finished(keep=0))
        self.layout_.addStretch(1)
        self.layout_.addWidget(self.clear_button)

    def clear_finished(self, keep: int | None = None) -> int:
        """Remove ended jobs from the list, all but the ``keep`` newest; returns how many went."""
        keep = self.KEEP_FINISHED if keep is None else int(keep)
        ended = [i for i, j in enumerate(self.jobs) if j.state != "running"]
        drop = set(ended[:max(len(ended) - keep, 0)])
        for i in sorted(drop, reverse=True):
            row = self.rows.pop(i)
            self.jobs.pop(i)
            self.layout_.removeWidget(row)
            row.deleteLater()
        return len(drop)

    def start(self, name: str, fn: Callable[[Progress], object],
              on_done: Callable[[Job], None] | None = None) -> Job:
        """Run ``fn(progress)`` in the background and list it."""
        job = Job(name, fn, self)
        row = JobRow(job)
        self.jobs.append(job)
        self.rows.append(row)
        self.layout_.insertWidget(0, row)
        job.progressed.connect(lambda f, m: self.job_progressed.emit(name, f, m))

        def ended(state: str) -> None:
            self.job_ended.emit(name, state)
            if on_done is not None:
                on_done(job)
            self.clear_finished()

        job.state_changed.connect(ended)
        job.start()
        self.job_started.emit(name)
        return job

    def running(self) -> list[Job]:
        return [j for j in self.jobs if j.state == "running"]

    def cancel_all(self, keep=()) -> None:
        """Cancel every running job but those in ``keep``."""
        for j in self.running():
            if not any(j is k for k in keep):
                j.cancel()
