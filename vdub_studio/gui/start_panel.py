"""What the window shows before a project is open: New, Open and the recent projects.

An empty window with enabled transport buttons invites clicks that do
nothing; this page offers the three things that can be done instead.
"""

from __future__ import annotations

from pathlib import Path

from PySide6.QtCore import Qt, Signal
from PySide6.QtWidgets import QHBoxLayout, QLabel, QListWidget, QListWidgetItem, QPushButton, QVBoxLayout, QWidget


class StartPanel(QWidget):
    """New project, Open project, and the recent projects (double-click or Enter opens one)."""

    new_requested = Signal()
    open_requested = Signal()
    recent_requested = Signal(str)

    def __init__(self, recent: list[str], parent: QWidget | None = None) -> None:
        super().__init__(parent)
        title = QLabel("<h2>VDub Studio</h2>Make the actor speak the dub: start a project or open one.")
        title.setAlignment(Qt.AlignmentFlag.AlignCenter)
        self.new_button = QPushButton("New project...  (Ctrl+N)")
        self.open_button = QPushButton("Open project...  (Ctrl+O)")
        for b in (self.new_button, self.open_button):
            b.setMinimumHeight(36)
        self.new_button.clicked.connect(self.new_requested)
        self.open_button.clicked.connect(self.open_requested)
        buttons = QHBoxLayout()
        buttons.addStretch(1)
        buttons.addWidget(self.new_button)
        buttons.addWidget(self.open_button)
        buttons.addStretch(1)
        self.recent = QListWidget()
        self.recent.setMaximumWidth(720)
        self.recent.itemActivated.connect(lambda item: self.recent_requested.emit(item.data(Qt.ItemDataRole.UserRole)))
        self.recent_label = QLabel("Recent projects")
        self.set_recent(recent)
        lay = QVBoxLayout(self)
        lay.addStretch(1)
        lay.addWidget(title)
        lay.addLayout(buttons)
        lay.addSpacing(16)
        lay.addWidget(self.recent_label, 0, Qt.AlignmentFlag.AlignHCenter)
        lay.addWidget(self.recent, 0, Qt.AlignmentFlag.AlignHCenter)
        lay.addStretch(2)

    def set_recent(self, recent: list[str]) -> None:
        """Show ``recent`` project folders (the name first, the path in small print)."""
        self.recent.clear()
        for path in recent:
            item = QListWidgetItem(f"{Path(path).name}    {Path(path).parent}")
            item.setData(Qt.ItemDataRole.UserRole, path)
            item.setToolTip(path)
            self.recent.addItem(item)
        self.recent.setVisible(bool(recent))
        self.recent_label.setVisible(bool(recent))
