"""The metrics panel: the quality figures of the current state, when the pipeline computes them.

The figures (closure hit rate, mouth-opening correlation, bit-exactness
outside the mask, flicker) come from the session as a flat ``{name: value}``
dict; computing them is a job, because it re-tracks the composite. Each row
says in words what it measures, its unit and its aim, and is green when the
aim is met and amber when it needs attention (:data:`vdub_studio.gui.labels.METRICS`).
"""

from __future__ import annotations

from PySide6.QtCore import Signal
from PySide6.QtGui import QColor
from PySide6.QtWidgets import QLabel, QPushButton, QTableWidget, QTableWidgetItem, QVBoxLayout, QWidget

from vdub_studio.gui.labels import metric_for

PASS, ATTENTION = QColor(90, 200, 110), QColor(240, 170, 50)


class MetricsPanel(QWidget):
    """Table of figures, and a button that asks for them to be computed."""

    compute_requested = Signal()

    def __init__(self, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.table = QTableWidget(0, 3)
        self.table.setHorizontalHeaderLabels(["measure", "value", "aim"])
        self.table.horizontalHeader().setStretchLastSection(True)
        self.table.verticalHeader().hide()
        self.note = QLabel("not computed yet")
        self.note.setWordWrap(True)
        self.verdicts: dict[str, str] = {}   #: figure name -> "pass" / "attention" (figures with an aim)
        self.button = QPushButton("Compute metrics")
        self.button.clicked.connect(self.compute_requested)
        lay = QVBoxLayout(self)
        lay.addWidget(self.note)
        lay.addWidget(self.table, 1)
        lay.addWidget(self.button)

    def set_available(self, on: bool) -> None:
        """Whether the session can compute metrics at all."""
        self.button.setEnabled(on)
        if not on:
            self.note.setText("the pipeline does not compute metrics yet")

    def show_metrics(self, figures: dict) -> None:
        """One row per figure: words, value with its unit, aim; coloured pass / attention."""
        rows = [(k, v) for k, v in figures.items() if not isinstance(v, (dict, list))]
        self.table.setRowCount(len(rows))
        self.verdicts = {}
        for i, (k, v) in enumerate(rows):
            m = metric_for(k)
            value = "yes" if v is True else "no" if v is False else f"{v:.3g}" if isinstance(v, float) else str(v)
            if m.unit and not isinstance(v, bool):
                value += f" {m.unit}"
            cells = [QTableWidgetItem(m.label), QTableWidgetItem(value), QTableWidgetItem(m.aim)]
            if m.passes is not None:
                ok = bool(m.passes(v))
                self.verdicts[k] = "pass" if ok else "attention"
                cells[1].setForeground(PASS if ok else ATTENTION)
                cells[2].setText(f"{m.aim}  ({'met' if ok else 'needs attention'})")
            for j, c in enumerate(cells):
                c.setToolTip(m.tip)
                self.table.setItem(i, j, c)
        self.table.resizeColumnToContents(0)
        attention = [k for k, st in self.verdicts.items() if st == "attention"]
        self.note.setText(f"{len(rows)} figures for the current state"
                          + (f"; {len(attention)} need attention" if attention else "; every aim is met"
                             if self.verdicts else ""))
