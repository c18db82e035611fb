"""The export dialog: what to write, and where; the Session writes it as a job.

The Session writes under a temporary name and renames when complete, so a
cancelled export leaves no half file behind. The suggested names never are the
clips themselves (the project folder is named after the target: ``clip.mp4``
-> ``clip.vdub``, so the video suggestion is ``clip_dub.mp4``), and OK asks
before replacing an existing file. The dialog says how a video export will be
signed (its content credentials, ``docs/provenance.md``); leaving them out
takes an explicit tick.
"""

from __future__ import annotations

from pathlib import Path

from PySide6.QtWidgets import (QCheckBox, QComboBox, QDialog, QDialogButtonBox, QFileDialog, QFormLayout,
                               QHBoxLayout, QLabel, QLineEdit, QMessageBox, QPushButton, QWidget)

from vdub_studio.pipeline.signing import signing_state

#: Formats that carry content credentials (the data exports do not show a face).
SIGNED_FORMATS = ("mp4", "prores", "png", "review")

#: suffix added to the project name in the suggested output name, per format
NAME_TAGS = {"mp4": "_dub", "prores": "_dub", "png": "_frames", "review": "_review", "curves_csv": "_curves",
             "livelink_csv": "_livelink", "textgrid": ""}

#: (format id passed to ``Session.export``, label, file suffix; "" for a folder)
FORMATS = (
    ("mp4", "MP4 (H.264 + dubbed audio)", ".mp4"),
    ("prores", "ProRes 422 HQ (.mov)", ".mov"),
    ("png", "PNG sequence (folder)", ""),
    ("review", "Side-by-side review (.mp4)", ".mp4"),
    ("curves_csv", "Curves (CSV)", ".csv"),
    ("livelink_csv", "Curves (Live Link Face CSV)", ".csv"),
    ("textgrid", "Events and alignment (TextGrid)", ".TextGrid"),
)


class ExportDialog(QDialog):
    """Pick a format and an output path."""

    def __init__(self, default_dir: Path, name: str, parent: QWidget | None = None, *,
                 available: set[str] | None = None) -> None:
        super().__init__(parent)
        self.setWindowTitle("Export")
        self.default_dir, self.name = Path(default_dir), name
        self._confirmed: Path | None = None  # a path the user already agreed to replace
        self.format = QComboBox()
        for i, (fid, label, _) in enumerate(FORMATS):
            self.format.addItem(label, fid)
            if available is not None and fid not in available:
                item = self.format.model().item(i)
                item.setEnabled(False)
                item.setToolTip("the pipeline of this version cannot write this format yet")
        self.path = QLineEdit()
        browse = QPushButton("Browse...")
        browse.clicked.connect(self._browse)
        row = QHBoxLayout()
        row.addWidget(self.path, 1)
        row.addWidget(browse)
        form = QFormLayout(self)
        form.addRow("format", self.format)
        form.addRow("output", row)
        usable, sentence = signing_state()
        self.signing = QLabel(("Content credentials: " if usable else "Cannot sign: ") + sentence)
        self.signing.setWordWrap(True)
        self.signing_usable = usable
        self.unsigned = QCheckBox("Export without content credentials (nothing in the file says the face was altered)")
        form.addRow("provenance", self.signing)
        form.addRow("", self.unsigned)
        buttons = QDialogButtonBox(QDialogButtonBox.StandardButton.Ok | QDialogButtonBox.StandardButton.Cancel)
        buttons.accepted.connect(self.accept)
        buttons.rejected.connect(self.reject)
        form.addRow(buttons)
        self.format.currentIndexChanged.connect(self._suggest)
        self._suggest()

    def chosen(self) -> tuple[Path, str]:
        """(output path, format id)."""
        return Path(self.path.text()), str(self.format.currentData())

    def provenance(self) -> bool:
        """Whether the export carries content credentials (False only when the user ticked it off)."""
        return not self.unsigned.isChecked()

    def select(self, fmt: str, path: Path | None = None) -> None:
        """Preselect a format (and a path), as a user would."""
        self.format.setCurrentIndex([f for f, _, _ in FORMATS].index(fmt))
        if path is not None:
            self.path.setText(str(path))

    def accept(self) -> None:
        """Close with OK, after asking whether to replace an existing output."""
        path = Path(self.path.text())
        if self._confirmed != path and path.is_file() and not self.confirm_overwrite(path):
            return
        super().accept()

    def confirm_overwrite(self, path: Path) -> bool:
        """Ask whether to replace ``path`` (a modal question; tests replace this method)."""
        answer = QMessageBox.question(self, "Export", f"{path.name} already exists. Replace it?",
                                      QMessageBox.StandardButton.Yes | QMessageBox.StandardButton.No,
                                      QMessageBox.StandardButton.No)
        return answer == QMessageBox.StandardButton.Yes

    def _suggest(self) -> None:
        fid, _, suffix = FORMATS[self.format.currentIndex()]
        for w in (self.signing, self.unsigned):
            w.setVisible(fid in SIGNED_FORMATS)
        self.path.setText(str(self.default_dir / f"{self.name}{NAME_TAGS.get(fid, '_export')}{suffix}"))

    def _browse(self) -> None:
        fid, _, suffix = FORMATS[self.format.currentIndex()]
        if not suffix:
            p = QFileDialog.getExistingDirectory(self, "Export folder", str(self.default_dir))
        else:  # the save dialog itself asks before replacing a file: OK does not ask again
            p, _ = QFileDialog.getSaveFileName(self, "Export to", self.path.text(), f"*{suffix}")
        if p:
            self.path.setText(p)
            self._confirmed = Path(p) if suffix else None
