"""The Shots dock: a reel's shots with thumbnails, status, a filter, and the batch buttons.

Why a model and a view: the rows change from two sides (the editor's review
and a batch's progress), and a table model lets both update a row in place
without rebuilding the list under the user's selection. The panel only shows
and asks; :mod:`vdub_studio.gui.reel_controller` opens shots, writes the
statuses and runs the batches. Filtering and the status rules are Qt-free
(:mod:`vdub_studio.pipeline.reel_review`).
"""

from __future__ import annotations

from PySide6.QtCore import (QAbstractTableModel, QItemSelectionModel, QModelIndex, QSize, QSortFilterProxyModel, Qt,
                            QTimer, Signal)
from PySide6.QtGui import QBrush, QColor, QFont, QKeyEvent, QPixmap
from PySide6.QtWidgets import (QAbstractItemView, QApplication, QComboBox, QHBoxLayout, QHeaderView, QLabel, QMenu,
                               QPushButton, QStyle, QStyledItemDelegate, QStyleOptionProgressBar, QTableView,
                               QToolButton, QVBoxLayout, QWidget)

from vdub_studio.core.reel import Shot, ShotStatus
from vdub_studio.pipeline.reel_review import FILTERS, THUMB_WIDTH, face_text, filter_counts, shot_matches, status_text

COLUMNS = ("#", "Shot", "Status", "In", "Out", "Face", "Notes")
#: The role that carries a running shot's progress, (fraction, message), for the status delegate.
PROGRESS_ROLE = int(Qt.ItemDataRole.UserRole) + 1
_STATUS_COLOURS = {ShotStatus.PENDING: QColor(150, 150, 150), ShotStatus.ANALYSED: QColor(90, 160, 230),
                   ShotStatus.NEEDS_REVIEW: QColor(235, 160, 40), ShotStatus.APPROVED: QColor(70, 180, 90),
                   ShotStatus.SKIPPED: QColor(130, 130, 130)}


class ShotTableModel(QAbstractTableModel):
    """The reel's shots as rows; progress and thumbnails are kept beside them by shot name.

    The Notes cell is editable; an edit is only asked for (:attr:`note_edited`):
    the controller writes it to ``reel.json`` and the row shows what was saved.
    """

    note_edited = Signal(str, str)   #: (shot, the new notes)

    def __init__(self, parent=None) -> None:
        super().__init__(parent)
        self.shots: list[Shot] = []
        self.timecodes: dict[str, tuple[str, str]] = {}   #: name -> (record in, record out)
        self.progress: dict[str, tuple[float, str]] = {}
        self.thumbnails: dict[str, QPixmap] = {}
        self.current: str | None = None

    def rowCount(self, parent=QModelIndex()) -> int:
        return 0 if parent.isValid() else len(self.shots)

    def columnCount(self, parent=QModelIndex()) -> int:
        return 0 if parent.isValid() else len(COLUMNS)

    def headerData(self, section, orientation, role=Qt.ItemDataRole.DisplayRole):
        if orientation == Qt.Orientation.Horizontal and role == Qt.ItemDataRole.DisplayRole:
            return COLUMNS[section]
        return None

    def row_of(self, name: str) -> int:
        return next((i for i, s in enumerate(self.shots) if s.name == name), -1)

    def set_shots(self, shots: list[Shot], timecodes: dict[str, tuple[str, str]]) -> None:
        """New statuses of the same shots update their rows in place; another shot list resets the table."""
        if [s.name for s in shots] == [s.name for s in self.shots]:
            self.shots, self.timecodes = list(shots), dict(timecodes)
            self._changed(0, len(shots) - 1)
            return
        self.beginResetModel()
        self.shots, self.timecodes = list(shots), dict(timecodes)
        self.progress = {k: v for k, v in self.progress.items() if any(s.name == k for s in shots)}
        self.endResetModel()

    def set_progress(self, name: str, fraction: float | None, message: str = "") -> None:
        """Show a running shot's progress in its row (None: it is not running)."""
        if fraction is None:
            self.progress.pop(name, None)
        else:
            self.progress[name] = (float(fraction), message)
        row = self.row_of(name)
        if row >= 0:
            self._changed(row, row)

    def set_thumbnail(self, name: str, pixmap: QPixmap) -> None:
        self.thumbnails[name] = pixmap
        row = self.row_of(name)
        if row >= 0:
            self.dataChanged.emit(self.index(row, 1), self.index(row, 1))

    def set_current(self, name: str | None) -> None:
        old, self.current = self.current, name
        for n in (old, name):
            row = self.row_of(n) if n else -1
            if row >= 0:
                self._changed(row, row)

    def _changed(self, a: int, b: int) -> None:
        if b >= a:
            self.dataChanged.emit(self.index(a, 0), self.index(b, len(COLUMNS) - 1))

    def flags(self, index: QModelIndex) -> Qt.ItemFlag:
        flags = super().flags(index)
        if index.isValid() and COLUMNS[index.column()] == "Notes":
            flags |= Qt.ItemFlag.ItemIsEditable
        return flags

    def setData(self, index: QModelIndex, value, role=Qt.ItemDataRole.EditRole) -> bool:
        if not index.isValid() or role != Qt.ItemDataRole.EditRole or COLUMNS[index.column()] != "Notes":
            return False
        shot = self.shots[index.row()]
        text = " ".join(str(value or "").split())   # one line: the notes are a cell and a CSV-like field
        if text != shot.notes:
            self.note_edited.emit(shot.name, text)
        return True

    def data(self, index: QModelIndex, role=Qt.ItemDataRole.DisplayRole):
        if not index.isValid():
            return None
        shot = self.shots[index.row()]
        col = COLUMNS[index.column()]
        running = self.progress.get(shot.name)
        if role == Qt.ItemDataRole.EditRole and col == "Notes":
            return shot.notes
        if role == Qt.ItemDataRole.DisplayRole:
            tc_in, tc_out = self.timecodes.get(shot.name, (shot.record_in, ""))
            if col == "Status" and running is not None:
                f, message = running
                return f"{message or 'running'} {f * 100:.0f} %"
            return {"#": str(index.row() + 1), "Shot": shot.name,
                    "Status": status_text(shot), "In": tc_in, "Out": tc_out, "Face": face_text(shot),
                    "Notes": shot.notes}[col]
        if role == Qt.ItemDataRole.ToolTipRole:
            if col == "Status":
                return status_text(shot, full=True)
            if col == "Notes":
                return shot.notes or None
            return f"{shot.name}: {shot.frames} frames, {shot.start}-{shot.stop - 1} of the picture"
        if role == Qt.ItemDataRole.DecorationRole and col == "Shot":
            return self.thumbnails.get(shot.name)
        if role == Qt.ItemDataRole.ForegroundRole and col == "Status":
            return QBrush(QColor(220, 60, 60) if shot.error else _STATUS_COLOURS[shot.status])
        if role == Qt.ItemDataRole.FontRole and shot.name == self.current:
            font = QFont()
            font.setBold(True)
            return font
        if role == PROGRESS_ROLE and col == "Status":
            return running
        if role == Qt.ItemDataRole.UserRole:
            return shot.name
        return None


class ShotFilterModel(QSortFilterProxyModel):
    """Passes the rows of the chosen filter (:func:`~vdub_studio.pipeline.reel_review.shot_matches`)."""

    def __init__(self, parent=None) -> None:
        super().__init__(parent)
        self.which = "all"

    def set_filter(self, which: str) -> None:
        if which not in FILTERS:
            raise ValueError(f"filter must be one of {FILTERS}")
        self.refilter(lambda: setattr(self, "which", which))

    def refilter(self, change=lambda: None) -> None:
        """Apply ``change`` and filter the rows again (Qt 6.9's begin/end pair where it exists)."""
        if hasattr(self, "beginFilterChange"):
            self.beginFilterChange()
            change()
            self.endFilterChange(QSortFilterProxyModel.Direction.Rows)
        else:   # older Qt: the call it has
            change()
            self.invalidateFilter()

    def filterAcceptsRow(self, row: int, parent: QModelIndex) -> bool:
        return shot_matches(self.sourceModel().shots[row], self.which)


class ProgressDelegate(QStyledItemDelegate):
    """The status cell of a running shot is a progress bar with its stage's words."""

    def paint(self, painter, option, index) -> None:
        running = index.data(PROGRESS_ROLE)
        if running is None:
            super().paint(painter, option, index)
            return
        bar = QStyleOptionProgressBar()
        bar.rect = option.rect.adjusted(2, 6, -2, -6)
        bar.minimum, bar.maximum = 0, 1000
        bar.progress = int(running[0] * 1000)
        bar.text = index.data(Qt.ItemDataRole.DisplayRole)
        bar.textVisible = True
        bar.state = option.state
        QApplication.style().drawControl(QStyle.ControlElement.CE_ProgressBar, bar, painter)


class ShotTable(QTableView):
    """Enter opens the current shot, as a double-click does; on the Notes cell both edit the notes (F2 too)."""

    open_requested = Signal(QModelIndex)

    def _on_notes(self, index: QModelIndex) -> bool:
        return index.isValid() and COLUMNS[index.column()] == "Notes"

    def mouseDoubleClickEvent(self, ev) -> None:
        index = self.indexAt(ev.position().toPoint())
        if self._on_notes(index):
            self.edit(index)
            ev.accept()
            return
        super().mouseDoubleClickEvent(ev)

    def keyPressEvent(self, ev: QKeyEvent) -> None:
        if self.state() == QAbstractItemView.State.EditingState:
            super().keyPressEvent(ev)
            return
        if ev.key() in (Qt.Key.Key_Return, Qt.Key.Key_Enter) and ev.modifiers() == Qt.KeyboardModifier.NoModifier:
            if self._on_notes(self.currentIndex()):
                self.edit(self.currentIndex())
                ev.accept()
                return
            if self.currentIndex().isValid():
                self.open_requested.emit(self.currentIndex())
                ev.accept()
                return
        super().keyPressEvent(ev)


class ShotsPanel(QWidget):
    """The Shots dock's content: filter, the table, review and batch buttons."""

    open_requested = Signal(str)             #: open this shot's project
    note_edited = Signal(str, str)           #: (shot, its new notes), to be saved
    approve_requested = Signal()             #: approve the open shot and open the next one to review
    needs_review_requested = Signal()        #: send the open shot back to review
    batch_requested = Signal(str, bool)      #: ("analyse" or "render", only the selected shots)
    cancel_requested = Signal()
    open_reel_requested = Signal()

    def __init__(self, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.model = ShotTableModel(self)
        self.model.note_edited.connect(self.note_edited)
        self.proxy = ShotFilterModel(self)
        self.proxy.setSourceModel(self.model)
        self.title = QLabel("no reel open: File > Open reel...")
        self.title.setWordWrap(True)
        self.filter = QComboBox()
        self.filter.setToolTip("Which shots the list shows; 'needs review' lists every analysed shot not yet approved")
        for which in FILTERS:
            self.filter.addItem(which, which)
        self.filter.currentIndexChanged.connect(lambda _i: self.set_filter(self.filter.currentData()))
        self.table = ShotTable()
        self.table.setModel(self.proxy)
        self.table.setSelectionBehavior(QAbstractItemView.SelectionBehavior.SelectRows)
        self.table.setSelectionMode(QAbstractItemView.SelectionMode.ExtendedSelection)
        self.table.setEditTriggers(QAbstractItemView.EditTrigger.EditKeyPressed)   # F2 on Notes; double-click above
        self.table.setIconSize(QSize(THUMB_WIDTH, THUMB_WIDTH))
        self.table.setWordWrap(False)
        self.table.verticalHeader().hide()
        self.table.verticalHeader().setDefaultSectionSize(THUMB_WIDTH * 4 // 5 + 6)
        header = self.table.horizontalHeader()
        header.setSectionResizeMode(QHeaderView.ResizeMode.Interactive)
        header.setStretchLastSection(True)
        for col, width in zip(range(len(COLUMNS)), (24, THUMB_WIDTH + 72, 110, 92, 92, 150, 160)):
            self.table.setColumnWidth(col, width)
        self.table.setItemDelegateForColumn(COLUMNS.index("Status"), ProgressDelegate(self.table))
        self.table.doubleClicked.connect(self._open_index)
        self.table.open_requested.connect(self._open_index)

        self.approve_button = QPushButton("Approve && next")
        self.approve_button.setToolTip("Approve the open shot and open the next one that needs review (Ctrl+Return)")
        self.approve_button.clicked.connect(self.approve_requested)
        self.review_button = QPushButton("Needs review")
        self.review_button.setToolTip("Send the open shot back to review (Ctrl+Shift+Return)")
        self.review_button.clicked.connect(self.needs_review_requested)
        self.analyse_button = self._batch_button("Analyse", "analyse")
        self.render_button = self._batch_button("Render", "render")
        self.cancel_button = QPushButton("Cancel")
        self.cancel_button.setToolTip("Stop the running batch (every worker process it started ends)")
        self.cancel_button.clicked.connect(self.cancel_requested)
        self.cancel_button.setEnabled(False)

        lay = QVBoxLayout(self)
        lay.setContentsMargins(2, 2, 2, 2)
        top = QHBoxLayout()
        top.addWidget(self.title, 1)
        top.addWidget(self.filter)
        lay.addLayout(top)
        lay.addWidget(self.table, 1)
        review = QHBoxLayout()
        review.addWidget(self.approve_button)
        review.addWidget(self.review_button)
        lay.addLayout(review)
        batch = QHBoxLayout()
        for w in (self.analyse_button, self.render_button, self.cancel_button):
            batch.addWidget(w)
        lay.addLayout(batch)
        self.set_reel_open(False)

    def _batch_button(self, text: str, kind: str) -> QToolButton:
        button = QToolButton()
        button.setText(text)
        button.setPopupMode(QToolButton.ToolButtonPopupMode.InstantPopup)
        button.setToolButtonStyle(Qt.ToolButtonStyle.ToolButtonTextOnly)
        menu = QMenu(button)
        menu.addAction(f"{text} selected shots", lambda: self.batch_requested.emit(kind, True))
        menu.addAction(f"{text} all shots", lambda: self.batch_requested.emit(kind, False))
        button.setMenu(menu)
        button.setToolTip(f"{text} the selected shots, or all of them, in parallel on Ray")
        return button

    # ----------------------------------------------------------------- state
    def set_reel_open(self, on: bool) -> None:
        for w in (self.approve_button, self.review_button, self.analyse_button, self.render_button, self.filter):
            w.setEnabled(on)

    def set_reel(self, name: str, shots: list[Shot], timecodes: dict[str, tuple[str, str]]) -> None:
        """Show a reel's shots (keeps the filter and the selection where the shots stay the same)."""
        self.title.setText(f"<b>{name}</b>")
        self.model.set_shots(shots, timecodes)
        self._count_filters()
        self.proxy.refilter()
        self.set_reel_open(True)

    def set_running(self, on: bool) -> None:
        self.cancel_button.setEnabled(on)
        self.analyse_button.setEnabled(not on)
        self.render_button.setEnabled(not on)

    def set_filter(self, which: str) -> None:
        self.proxy.set_filter(which)
        i = self.filter.findData(which)
        if i >= 0 and i != self.filter.currentIndex():
            self.filter.setCurrentIndex(i)

    def _count_filters(self) -> None:
        counts = filter_counts(self.model.shots)
        for i, which in enumerate(FILTERS):
            self.filter.setItemText(i, f"{which} ({counts[which]})")

    def visible_shots(self) -> list[str]:
        """The names of the rows the filter shows, in order."""
        return [self.proxy.index(r, 0).data(Qt.ItemDataRole.UserRole) for r in range(self.proxy.rowCount())]

    def selected_shots(self) -> list[str]:
        rows = sorted({i.row() for i in self.table.selectionModel().selectedRows()})
        return [self.proxy.index(r, 0).data(Qt.ItemDataRole.UserRole) for r in rows]

    def select_shot(self, name: str) -> None:
        """Make ``name`` the table's current row (when the filter shows it)."""
        row = self.model.row_of(name)
        if row < 0:
            return
        index = self.proxy.mapFromSource(self.model.index(row, 0))
        if index.isValid():
            flags = QItemSelectionModel.SelectionFlag
            self.table.selectionModel().setCurrentIndex(index, flags.ClearAndSelect | flags.Rows)
            # once the dock has its size (a reel opening with its first shot has not laid it out yet)
            QTimer.singleShot(0, lambda: index.isValid() and self.table.scrollTo(index))

    def _open_index(self, index: QModelIndex) -> None:
        name = index.data(Qt.ItemDataRole.UserRole)
        if name:
            self.open_requested.emit(name)
