"""Help > About: the same facts as ``vdub-studio --version`` (version, commit, model hashes).

A dubbing house that must say which program and which models made a shot
reads them here; the text is selectable so it can be pasted into a report.
"""

from __future__ import annotations

from PySide6.QtCore import Qt
from PySide6.QtWidgets import QDialog, QDialogButtonBox, QLabel, QVBoxLayout, QWidget

from vdub_studio.pipeline.about import version_text


class AboutDialog(QDialog):
    """Version, commit and model hashes, selectable."""

    def __init__(self, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.setWindowTitle("About VDub Studio")
        self.text = QLabel(version_text())
        self.text.setTextInteractionFlags(Qt.TextInteractionFlag.TextSelectableByMouse)
        self.text.setStyleSheet("font-family: monospace")
        intro = QLabel("<b>VDub Studio</b>: visual dubbing after Garrido et al., VDub (Eurographics 2015). "
                       "Every export carries signed content credentials saying that the face was altered.")
        intro.setWordWrap(True)
        buttons = QDialogButtonBox(QDialogButtonBox.StandardButton.Close)
        buttons.rejected.connect(self.reject)
        lay = QVBoxLayout(self)
        for w in (intro, self.text, buttons):
            lay.addWidget(w)


def show_about(win) -> None:
    """Open the About dialog over ``win``."""
    AboutDialog(win).exec()
