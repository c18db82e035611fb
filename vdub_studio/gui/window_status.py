"""The analysis's progress in the window: a bar in the status bar and "analysing..." over the tiers.

A new project has nothing to show in its tiers until the analysis ends;
saying so (with how far it is) keeps the editor from wondering whether
anything is happening.
"""

from __future__ import annotations

from PySide6.QtWidgets import QProgressBar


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
