"""The metrics panel: the quality figures of the current state, when the pipeline computes them.

The figures (closure hit rate, mouth-opening correlation, bit-exactness
outside the mask, flicker) come from the session as a flat ``{name: value}``
dict; computing them is a job, because it re-tracks the composite.
"""

from __future__ import annotations

from PySide6.QtCore import Signal
from PySide6.QtWidgets import QLabel, QPushButton, QTableWidget, QTableWidgetItem, QVBoxLayout, QWidget


class MetricsPanel(QWidget):
    """Table of figures, and a button that asks for them to be computed."""

    compute_requested = Signal()

    def __init__(self, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.table = QTableWidget(0, 2)
        self.table.setHorizontalHeaderLabels(["figure", "value"])
        self.table.horizontalHeader().setStretchLastSection(True)
        self.table.verticalHeader().hide()
        self.note = QLabel("not computed yet")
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
        rows = [(k, v) for k, v in figures.items() if not isinstance(v, (dict, list))]
        self.table.setRowCount(len(rows))
        for i, (k, v) in enumerate(rows):
            self.table.setItem(i, 0, QTableWidgetItem(str(k)))
            self.table.setItem(i, 1, QTableWidgetItem(f"{v:.4g}" if isinstance(v, float) else str(v)))
        self.table.resizeColumnToContents(0)
        self.note.setText(f"{len(rows)} figures for the current state")
