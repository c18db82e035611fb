"""The export dialog: what to write, which part, at what quality, and where; the Session writes it as a job.

The range is the whole shot, the in/out marks (I/O) or the selected span;
the quality applies to the H.264 formats (ProRes and PNG are fixed by their
format). Burn in timecode (the video formats, on by default for the review
render) draws each frame's timecode and frame number (``pipeline.burnin``).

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
SIGNED_FORMATS = ("mp4", "prores", "prores4444", "dnxhr", "png", "png16", "exr", "review")

#: suffix added to the project name in the suggested output name, per format
NAME_TAGS = {"mp4": "_dub", "prores": "_dub", "prores4444": "_dub", "dnxhr": "_dub", "png": "_frames",
             "png16": "_frames16", "exr": "_exr", "review": "_review", "curves_csv": "_curves",
             "livelink_csv": "_livelink", "textgrid": ""}

#: (format id passed to ``Session.export``, label, file suffix; "" for a folder)
FORMATS = (
    ("mp4", "MP4 (H.264 + dubbed audio)", ".mp4"),
    ("prores", "ProRes 422 HQ (.mov)", ".mov"),
    ("prores4444", "ProRes 4444 (.mov)", ".mov"),
    ("dnxhr", "DNxHR HQX (.mov)", ".mov"),
    ("png", "PNG sequence (folder)", ""),
    ("png16", "16-bit PNG sequence for VFX (folder)", ""),
    ("exr", "OpenEXR sequence for VFX, half-float linear (folder)", ""),
    ("review", "Side-by-side review (.mp4)", ".mp4"),
    ("curves_csv", "Curves (CSV)", ".csv"),
    ("livelink_csv", "Curves (Live Link Face CSV)", ".csv"),
    ("textgrid", "Events and alignment (TextGrid)", ".TextGrid"),
)


#: (quality id, label, H.264 CRF: lower is better and larger)
QUALITIES = (("high", "High (master, CRF 18)", 18), ("review", "Review (smaller, CRF 23)", 23),
             ("draft", "Draft (smallest, CRF 28)", 28))
#: formats whose quality the dialog sets (the H.264 ones)
QUALITY_FORMATS = {"mp4", "review"}
#: formats that are video frames (a range applies to them)
RANGE_FORMATS = {"mp4", "prores", "prores4444", "dnxhr", "png", "png16", "exr", "review"}


class ExportDialog(QDialog):
    """Pick a format, a range, a quality and an output path.

    ``ranges`` maps "in_out" and "selection" to target frames ``(start, stop)``
    when the editor has marks or a selection; the whole shot is always offered.
    """

    def __init__(self, default_dir: Path, name: str, parent: QWidget | None = None, *,
                 available: set[str] | None = None, ranges: dict | None = None) -> None:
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
        self.path.setMinimumWidth(560)    # the whole path, not its last 30 characters
        self.range = QComboBox()
        self.range.addItem("Whole shot", None)
        labels = {"in_out": "In to out (I/O marks)", "selection": "Selected span"}
        for key, rng in (ranges or {}).items():
            if rng is not None and key in labels:
                self.range.addItem(f"{labels[key]}: frames {rng[0]}-{rng[1] - 1}", tuple(rng))
        self.range.setToolTip("Which frames to write: the whole shot, between the in and out marks, or the selection")
        self.quality = QComboBox()
        for qid, label, crf in QUALITIES:
            self.quality.addItem(label, crf)
        self.quality.setToolTip("H.264 quality: lower CRF is better and larger; ProRes and PNG are fixed")
        # a reviewer's note names a frame by its timecode: on by default for the review render
        self.burn_in = QCheckBox("Burn in timecode")
        self.burn_in.setToolTip("Draw each frame's timecode and frame number at the foot of each panel "
                                "(meant for review renders)")
        self.range_note = QLabel("")
        browse = QPushButton("Browse...")
        browse.clicked.connect(self._browse)
        row = QHBoxLayout()
        row.addWidget(self.path, 1)
        row.addWidget(browse)
        form = QFormLayout(self)
        form.addRow("format", self.format)
        form.addRow("range", self.range)
        form.addRow("quality", self.quality)
        form.addRow("", self.burn_in)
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
        self.resize(760, self.sizeHint().height())

    def chosen(self) -> tuple[Path, str]:
        """(output path, format id)."""
        return Path(self.path.text()), str(self.format.currentData())

    def provenance(self) -> bool:
        """Whether the export carries content credentials (False only when the user ticked it off)."""
        return not self.unsigned.isChecked()
    def options(self) -> dict:
        """``frame_range`` (None: the whole shot), ``crf`` (None: not H.264) and ``burn_in`` for the export
        (whether it is signed is :meth:`provenance`)."""
        fmt = str(self.format.currentData())
        rng = self.range.currentData() if fmt in RANGE_FORMATS else None
        return {"frame_range": tuple(rng) if rng else None,
                "crf": int(self.quality.currentData()) if fmt in QUALITY_FORMATS else None,
                "burn_in": fmt in RANGE_FORMATS and self.burn_in.isChecked()}

    def select_range(self, which: str) -> bool:
        """Pick "whole", "in_out" or "selection" (False when that range is not offered)."""
        prefix = {"whole": "Whole", "in_out": "In to out", "selection": "Selected"}[which]
        for i in range(self.range.count()):
            if self.range.itemText(i).startswith(prefix):
                self.range.setCurrentIndex(i)
                return True
        return False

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
        self.quality.setEnabled(fid in QUALITY_FORMATS)
        self.range.setEnabled(fid in RANGE_FORMATS)
        self.burn_in.setEnabled(fid in RANGE_FORMATS)
        self.burn_in.setChecked(fid == "review")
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
