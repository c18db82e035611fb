"""The consent records dialog: who agreed that their face may be altered (``docs/provenance.md``).

The dialog edits a copy; OK turns the rows into one ``SetConsentCommand`` on
the undo stack, so adding, editing or removing records is one undoable step
and the project is dirty until saved. A row that is incomplete keeps the
dialog open and says which field is wrong.
"""

from __future__ import annotations

import getpass

from PySide6.QtWidgets import (QDialog, QDialogButtonBox, QHBoxLayout, QHeaderView, QLabel, QPushButton,
                               QTableWidget, QTableWidgetItem, QVBoxLayout, QWidget)

from vdub_studio.core.commands import SetConsentCommand
from vdub_studio.core.consent import FIELDS, ConsentRecord, now_utc

HEADERS = ("performer", "agreement", "recorded by", "recorded at")
TIPS = ("the performer's name, or their role when the name is confidential",
        "a reference to the signed agreement: contract number, document id, URL",
        "who records the consent in this project", "when, as ISO 8601 (2026-12-18 or 2026-12-18T09:30:00Z)")


class ConsentDialog(QDialog):
    """A table of consent records with Add and Remove."""

    def __init__(self, records, parent: QWidget | None = None, *, recorder: str = "") -> None:
        super().__init__(parent)
        self.setWindowTitle("Consent records")
        self.recorder = recorder
        self.table = QTableWidget(0, len(FIELDS))
        self.table.setHorizontalHeaderLabels(HEADERS)
        header = self.table.horizontalHeader()
        for j, tip in enumerate(TIPS):
            self.table.horizontalHeaderItem(j).setToolTip(tip)
            header.setSectionResizeMode(j, QHeaderView.ResizeMode.Stretch if j < 2
                                        else QHeaderView.ResizeMode.ResizeToContents)
        for r in records:
            self._append(r.to_dict())
        intro = QLabel("One record per performer whose face this project alters. Every export carries them in "
                       "its content credentials.")
        intro.setWordWrap(True)
        self.error = QLabel()
        self.error.setStyleSheet("color: #e05040")
        self.error.setWordWrap(True)
        add, remove = QPushButton("Add"), QPushButton("Remove")
        add.clicked.connect(lambda: self._append({"recorded_by": self.recorder, "recorded_at": now_utc()}))
        remove.clicked.connect(self._remove_selected)
        row = QHBoxLayout()
        row.addWidget(add)
        row.addWidget(remove)
        row.addStretch(1)
        buttons = QDialogButtonBox(QDialogButtonBox.StandardButton.Ok | QDialogButtonBox.StandardButton.Cancel)
        buttons.accepted.connect(self.accept)
        buttons.rejected.connect(self.reject)
        lay = QVBoxLayout(self)
        for w in (intro, self.table):
            lay.addWidget(w)
        lay.addLayout(row)
        lay.addWidget(self.error)
        lay.addWidget(buttons)
        self.resize(760, 300)

    def _append(self, values: dict) -> None:
        i = self.table.rowCount()
        self.table.insertRow(i)
        for j, name in enumerate(FIELDS):
            self.table.setItem(i, j, QTableWidgetItem(str(values.get(name, ""))))

    def _remove_selected(self) -> None:
        for i in sorted({ix.row() for ix in self.table.selectedIndexes()}, reverse=True):
            self.table.removeRow(i)

    def records(self) -> tuple[ConsentRecord, ...]:
        """The rows as validated records (``ValueError`` naming the first bad row)."""
        out = []
        for i in range(self.table.rowCount()):
            values = [(self.table.item(i, j).text() if self.table.item(i, j) else "") for j in range(len(FIELDS))]
            try:
                out.append(ConsentRecord(*values).validated())
            except ValueError as exc:
                raise ValueError(f"row {i + 1}: {exc}") from None
        return tuple(out)

    def accept(self) -> None:
        """Close only when every row is a complete record."""
        try:
            self.records()
        except ValueError as exc:
            self.error.setText(str(exc))
            return
        super().accept()


def edit_consent(win) -> None:
    """Open the dialog on the window's project; OK pushes one undoable command when something changed."""
    session = win.session
    if session is None:
        return
    try:
        recorder = getpass.getuser()
    except (KeyError, OSError):
        recorder = ""
    dlg = ConsentDialog(session.project.consent, win, recorder=recorder)
    if dlg.exec() and list(dlg.records()) != list(session.project.consent):
        win.controller.push(SetConsentCommand(dlg.records()))   # the pre-flight follows the consent aspect
