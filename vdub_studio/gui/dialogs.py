"""The new-project dialog: target, dubber, optional dub audio and script, and where to keep it.

A dub audio without a dubber video makes an audio-driven project (docs/audio_driven.md).
"""

from __future__ import annotations

from pathlib import Path

from PySide6.QtWidgets import (QDialog, QDialogButtonBox, QFileDialog, QFormLayout, QHBoxLayout, QLabel,
                               QLineEdit, QPlainTextEdit, QPushButton, QWidget)

from vdub_studio.gui.project_flow import audio_problem, video_problem

VIDEO_FILTER = "Video (*.mp4 *.mov *.mkv *.avi *.mpg *.webm);;All files (*)"
AUDIO_FILTER = "Audio or video (*.wav *.flac *.mp3 *.m4a *.aac *.mp4 *.mov);;All files (*)"


class NewProjectDialog(QDialog):
    """Collects what ``Project.create`` needs."""

    def __init__(self, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.setWindowTitle("New project")
        self.fields: dict[str, QLineEdit] = {}
        form = QFormLayout(self)
        for key, label, flt in (("target", "target (actor) video", VIDEO_FILTER),
                                ("dubber", "dubber video (optional with a dub audio)", VIDEO_FILTER),
                                ("audio", "dub audio (optional)", AUDIO_FILTER),
                                ("folder", "project folder (.vdub)", None)):
            edit = QLineEdit()
            button = QPushButton("Browse...")
            button.clicked.connect(lambda _=False, k=key, f=flt: self._browse(k, f))
            row = QHBoxLayout()
            row.addWidget(edit, 1)
            row.addWidget(button)
            form.addRow(label, row)
            self.fields[key] = edit
        self.script = QPlainTextEdit()
        self.script.setPlaceholderText("The dubbed script (optional; English scripts give the most precise closures)")
        self.script.setMaximumHeight(90)
        form.addRow("script", self.script)
        self.error = QLabel("")
        self.error.setStyleSheet("color: #e05050")
        self.error.setWordWrap(True)
        form.addRow(self.error)
        buttons = QDialogButtonBox(QDialogButtonBox.StandardButton.Ok | QDialogButtonBox.StandardButton.Cancel)
        buttons.accepted.connect(self.accept)
        buttons.rejected.connect(self.reject)
        form.addRow(buttons)

    def _browse(self, key: str, flt: str | None) -> None:
        if flt is None:
            p, _ = QFileDialog.getSaveFileName(self, "Project folder", "", "VDub project (*.vdub)")
            if p and not p.endswith(".vdub"):
                p += ".vdub"
        else:
            p, _ = QFileDialog.getOpenFileName(self, "Choose file", "", flt)
        if p:
            self.fields[key].setText(p)
            if key == "target" and not self.fields["folder"].text():
                self.fields["folder"].setText(str(Path(p).with_suffix(".vdub")))

    def problem(self) -> str:
        """What keeps the dialog from creating a project ("" when nothing does).

        The videos are probed and the audio's first chunk decoded here, so a
        text file chosen by mistake is said in the form, which stays open
        with what was typed; nothing is written on disk.
        """
        f = {k: e.text().strip() for k, e in self.fields.items()}
        for key, name in (("target", "the target (actor) video"), ("dubber", "the dubber video")):
            if key == "dubber" and not f[key] and f["audio"]:
                continue  # a stem alone: the motion comes from the audio
            if not f[key]:
                return f"Choose {name}." if key == "target" else "Choose the dubber video, or a dub audio alone."
        if not f["folder"]:
            return "Choose where to keep the project (a .vdub folder)."
        folder = Path(f["folder"])
        if folder.exists():
            return f"{f['folder']} already exists; choose a new project folder."
        if not folder.parent.is_dir():
            return f"The folder {folder.parent} does not exist; choose where the project folder goes."
        for key, name in (("target", "the target (actor) video"), ("dubber", "the dubber video")):
            if not f[key]:
                continue  # no dubber video: an audio-driven project (the stem was checked above)
            problem = video_problem(f[key], name)
            if problem:
                return problem
        if f["audio"]:
            return audio_problem(f["audio"])
        return ""

    def accept(self) -> None:
        """Create only from complete, usable inputs; otherwise say what is wrong and stay open."""
        self.error.setText("checking the files...")
        self.error.repaint()
        problem = self.problem()
        self.error.setText(problem)
        if not problem:
            super().accept()

    def values(self) -> tuple[Path, Path, Path | None, Path | None, str | None]:
        """(folder, target, dubber or None, dub audio or None, script or None)."""
        f = {k: e.text().strip() for k, e in self.fields.items()}
        script = self.script.toPlainText().strip() or None
        dubber = Path(f["dubber"]) if f["dubber"] else None
        return Path(f["folder"]), Path(f["target"]), dubber, (Path(f["audio"]) if f["audio"] else None), script
