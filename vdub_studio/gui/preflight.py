"""The pre-flight panel: what to check about a shot before trusting the pipeline.

The rows are computed without Qt (:mod:`vdub_studio.pipeline.preflight`); the
panel shows them, coloured, and the face pickers of clips with several faces.
"""

from __future__ import annotations

from PySide6.QtCore import Signal
from PySide6.QtGui import QColor
from PySide6.QtWidgets import QLabel, QTableWidget, QTableWidgetItem, QVBoxLayout, QWidget

from vdub_studio.gui.face_picker import ROLES, FacePicker, chosen_index
from vdub_studio.pipeline.editing import EditingSession
from vdub_studio.pipeline.preflight import Check, session_checks

LEVEL_COLOURS = {"ok": QColor(90, 200, 110), "warn": QColor(240, 190, 60), "bad": QColor(230, 80, 70)}


class PreflightPanel(QWidget):
    """Table of pre-flight checks, coloured by severity; below it the face pickers of clips with several faces."""

    face_chosen = Signal(str, int)   #: (role, face index from the left) clicked by the editor

    def __init__(self, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.table = QTableWidget(0, 2)
        self.table.setHorizontalHeaderLabels(["check", "value"])
        self.table.horizontalHeader().setStretchLastSection(True)
        self.table.verticalHeader().hide()
        lay = QVBoxLayout(self)
        lay.addWidget(self.table, 1)
        legend = QLabel("<span style='color:#5ac86e'>green: fine</span> &nbsp; "
                        "<span style='color:#f0be3c'>amber: check it</span> &nbsp; "
                        "<span style='color:#e65046'>red: the shot cannot be dubbed as it is</span>")
        legend.setWordWrap(True)
        lay.addWidget(legend)
        self.faces_layout = QVBoxLayout()
        lay.addLayout(self.faces_layout)
        self.checks: list[Check] = []
        self.pickers: dict[str, FacePicker] = {}
        self.face_labels: dict[str, QLabel] = {}
        self._scan: dict = {}

    def show_faces(self, scan: dict, choices: dict) -> list[str]:
        """Show a picker per clip whose first frame has more than one face; returns those roles.

        ``scan`` is :func:`~vdub_studio.gui.face_picker.scan_faces`' result,
        ``choices`` maps a role to its stored choice (``project.face(role)``).
        """
        self._scan = dict(scan)
        for w in list(self.pickers.values()) + list(self.face_labels.values()):
            self.faces_layout.removeWidget(w)
            w.deleteLater()
        self.pickers.clear()
        self.face_labels.clear()
        for role in ROLES:
            if role not in scan or len(scan[role][1]) < 2:
                continue
            rgb, boxes = scan[role]
            label = QLabel()
            label.setWordWrap(True)
            picker = FacePicker(role, rgb, boxes, chosen_index(choices.get(role), boxes))
            picker.face_chosen.connect(self.face_chosen)
            self.face_labels[role], self.pickers[role] = label, picker
            self.faces_layout.addWidget(label)
            self.faces_layout.addWidget(picker)
        self.set_choices(choices)
        return list(self.pickers)

    def set_choices(self, choices: dict) -> None:
        """Highlight the stored choices (after a pick, an undo or a redo)."""
        for role, picker in self.pickers.items():
            picker.chosen = chosen_index(choices.get(role), picker.boxes)
            picker.update()
            k = len(picker.boxes)
            which = "not chosen yet (the capture follows its default)" if picker.chosen is None \
                else f"face {picker.chosen + 1}"
            self.face_labels[role].setText(f"<b>{role}</b>: {k} faces in the first frame; dubbing {which}. "
                                           "Click a face to choose it.")

    def show_checks(self, checks: list[Check]) -> None:
        self.checks = list(checks)
        self.table.setRowCount(len(checks))
        for i, c in enumerate(checks):
            a, b = QTableWidgetItem(c.name), QTableWidgetItem(c.value)
            b.setForeground(LEVEL_COLOURS[c.level])
            self.table.setItem(i, 0, a)
            self.table.setItem(i, 1, b)
        self.table.resizeColumnToContents(0)

    def update_from(self, session: EditingSession) -> None:
        """Recompute from what the session knows now."""
        self.show_checks(session_checks(session))
