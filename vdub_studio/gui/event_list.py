"""The event list: every lip event as a row, and the review queue (Aegisub's grid, Anchor's status).

The table reads the project's events and never changes them: an edited
cell becomes the same command the timeline would push (a boundary move, a
kind or a status), so the undo stack names it and the timeline follows. A
row click selects the event everywhere; a selection made elsewhere selects
its row. "Unverified only" turns the list into the review queue.
"""

from __future__ import annotations

from PySide6.QtCore import QAbstractTableModel, QModelIndex, QSortFilterProxyModel, Qt, Signal
from PySide6.QtGui import QBrush, QColor, QFont
from PySide6.QtWidgets import (QAbstractItemView, QCheckBox, QComboBox, QHBoxLayout, QHeaderView, QLabel,
                               QStyledItemDelegate, QTableView, QVBoxLayout, QWidget)

from vdub_studio.core.commands import MoveBoundaryCommand, SetEventKindCommand, SetEventStatusCommand
from vdub_studio.core.events import EventKind, EventStatus
from vdub_studio.core.timecode import frame_to_timecode, parse_position
from vdub_studio.gui.navigation import first_frame_in
from vdub_studio.gui.labels import (KIND_LABELS, SOURCE_LABELS, STATUS_LABELS, STATUS_LEGEND_HTML,
                                    long_closure_note)

COLUMNS = ("start", "end", "timecode", "kind", "source", "status", "note")
EDITABLE = {"start", "end", "kind", "status"}
HEADERS = {"start": "start (s)", "end": "end (s)", "timecode": "timecode", "kind": "kind", "source": "found by",
           "status": "status", "note": "note"}
TIPS = {"start": "Where the event starts, in seconds (type seconds or a timecode; snapped to a frame)",
        "end": "Where the event ends, in seconds (the first frame after it)",
        "timecode": "Timecode of the event's first frame",
        "kind": "What the mouth must do: close, lip to teeth, round, or keep part of the original",
        "source": "How the event was found: the script, the recognised speech, the dubber's lips, by hand, a TextGrid",
        "status": "automatic: not looked at yet; edited: changed by hand; verified: checked and approved (V)",
        "note": "The phone or word it came from"}
STATUS_BRUSHES = {EventStatus.AUTOMATIC: None, EventStatus.EDITED: QColor(250, 210, 90, 70),
                  EventStatus.VERIFIED: QColor(90, 220, 120, 80)}


def event_counts(events) -> tuple[int, int]:
    """(verified, total)."""
    events = list(events)
    return sum(e.status is EventStatus.VERIFIED for e in events), len(events)


class EventTableModel(QAbstractTableModel):
    """The events sorted by start, as rows; edits leave as commands through ``push``."""

    edit_refused = Signal(str)   #: why an edit was refused, or a warning about one that was made
    filled = Signal()   #: the first rows arrived (the columns are sized to them once)

    def __init__(self, doc, model, push, parent=None) -> None:
        super().__init__(parent)
        self.doc, self.time, self.push = doc, model, push
        self.rows = []
        self.reload()

    def reload(self) -> None:
        """Read the events again (after any command): changed rows in place, a reset only when rows come or go."""
        rows = sorted(self.doc.events, key=lambda e: e.start)
        if [e.id for e in rows] == [e.id for e in self.rows]:
            changed = [i for i, (a, b) in enumerate(zip(self.rows, rows)) if a != b]
            self.rows = rows
            if changed:
                self.dataChanged.emit(self.index(min(changed), 0), self.index(max(changed), len(COLUMNS) - 1))
            return
        first = not self.rows
        self.beginResetModel()
        self.rows = rows
        self.endResetModel()
        if first and rows:
            self.filled.emit()

    def rowCount(self, parent=QModelIndex()) -> int:
        return 0 if parent.isValid() else len(self.rows)

    def columnCount(self, parent=QModelIndex()) -> int:
        return len(COLUMNS)

    def headerData(self, section, orientation, role=Qt.ItemDataRole.DisplayRole):
        if orientation == Qt.Orientation.Horizontal:
            if role == Qt.ItemDataRole.DisplayRole:
                return HEADERS[COLUMNS[section]]
            if role == Qt.ItemDataRole.ToolTipRole:
                return TIPS[COLUMNS[section]]
        return None

    def flags(self, index):
        f = Qt.ItemFlag.ItemIsEnabled | Qt.ItemFlag.ItemIsSelectable
        if COLUMNS[index.column()] in EDITABLE:
            f |= Qt.ItemFlag.ItemIsEditable
        return f

    def data(self, index, role=Qt.ItemDataRole.DisplayRole):
        if not index.isValid():
            return None
        e, col = self.rows[index.row()], COLUMNS[index.column()]
        if role in (Qt.ItemDataRole.DisplayRole, Qt.ItemDataRole.EditRole):
            if col in ("start", "end"):
                v = getattr(e, col)
                return f"{v:.3f}" if role == Qt.ItemDataRole.DisplayRole else v
            if col == "timecode":
                tb = self.time.timebase
                return frame_to_timecode(self.time.tc_start + tb.frame_at(e.start + 1e-6), tb.fps)
            if col == "kind":
                return KIND_LABELS[e.kind] if role == Qt.ItemDataRole.DisplayRole else e.kind.value
            if col == "source":
                return SOURCE_LABELS[e.source]
            if col == "status":
                return STATUS_LABELS[e.status] if role == Qt.ItemDataRole.DisplayRole else e.status.value
            return e.label
        if role == Qt.ItemDataRole.UserRole:     # sort key
            return {"start": e.start, "end": e.end, "timecode": e.start}.get(col, self.data(index))
        if role == Qt.ItemDataRole.BackgroundRole:
            c = STATUS_BRUSHES[e.status]
            return QBrush(c) if c is not None else None
        if role == Qt.ItemDataRole.FontRole and col == "status":
            f = QFont()
            f.setBold(e.status is EventStatus.VERIFIED)
            f.setItalic(e.status is EventStatus.AUTOMATIC)
            return f
        return None

    def event_id(self, row: int) -> str:
        return self.rows[row].id

    def row_of(self, event_id: str) -> int:
        return next((i for i, e in enumerate(self.rows) if e.id == event_id), -1)

    def setData(self, index, value, role=Qt.ItemDataRole.EditRole) -> bool:
        if role != Qt.ItemDataRole.EditRole or not index.isValid():
            return False
        e, col = self.rows[index.row()], COLUMNS[index.column()]
        try:
            if col in ("start", "end"):
                return self._move(e, col, value)
            if col == "kind":
                kind = EventKind(value)
                if kind is not e.kind:
                    self.push(SetEventKindCommand(e.id, kind))
                return True
            if col == "status":
                status = EventStatus(value)
                if status is not e.status:
                    self.push(SetEventStatusCommand(e.id, status))
                return True
        except ValueError as exc:
            self.edit_refused.emit(str(exc))
        return False

    def _move(self, e, edge: str, value) -> bool:
        tb = self.time.timebase
        text = str(value).strip()
        if ":" in text:
            t = tb.time_of(parse_position(text, tb.fps, start_frame=self.time.tc_start))
        else:
            t = float(text.rstrip("s").strip())
        t = self.time.snap(t)
        i = self.rows.index(e)
        frame = 1.0 / self.time.fps
        lo = (self.rows[i - 1].end if i else 0.0) if edge == "start" else e.start + frame
        hi = e.end - frame if edge == "start" else (self.rows[i + 1].start if i + 1 < len(self.rows)
                                                    else self.time.duration)
        if not lo - 1e-9 <= t <= hi + 1e-9:
            self.edit_refused.emit(f"the {edge} must lie between {lo:.3f} s and {hi:.3f} s "
                                   "(inside its neighbours, at least one frame long)")
            return False
        if abs(t - getattr(e, edge)) > 1e-9:
            self.push(MoveBoundaryCommand(e.id, edge, t))
            a, b = (t, e.end) if edge == "start" else (e.start, t)
            note = long_closure_note(e.kind, a, b)
            if note:
                self.edit_refused.emit(note)
        return True


class _ChoiceDelegate(QStyledItemDelegate):
    """A drop-down of the kinds or statuses (the edit is committed when one is picked)."""

    def __init__(self, choices: dict, parent=None) -> None:
        super().__init__(parent)
        self.choices = choices   # value -> label

    def createEditor(self, parent, option, index):
        box = QComboBox(parent)
        for value, label in self.choices.items():
            box.addItem(label, value)
        box.activated.connect(lambda _i, b=box: self.commitData.emit(b))
        return box

    def setEditorData(self, editor, index):
        i = editor.findData(index.data(Qt.ItemDataRole.EditRole))
        editor.setCurrentIndex(max(i, 0))

    def setModelData(self, editor, model, index):
        model.setData(index, editor.currentData(), Qt.ItemDataRole.EditRole)


class _QueueFilter(QSortFilterProxyModel):
    """Sorting by the real values, and the review queue's filter (unverified only)."""

    unverified_only = False

    def filterAcceptsRow(self, row, parent) -> bool:  # noqa: D102
        if not self.unverified_only:
            return True
        return self.sourceModel().rows[row].status is not EventStatus.VERIFIED


class EventListPanel(QWidget):
    """The events as a sortable, editable table with the review queue's filter and a legend."""

    message = Signal(str)

    def __init__(self, controller, model, parent=None) -> None:
        super().__init__(parent)
        self.controller, self.model = controller, model
        self.table_model = EventTableModel(controller.doc, model, controller.push, self)
        self.table_model.edit_refused.connect(self.message)
        self.proxy = _QueueFilter(self)
        self.proxy.setSourceModel(self.table_model)
        self.proxy.setSortRole(Qt.ItemDataRole.UserRole)
        self.view = QTableView()
        self.view.setModel(self.proxy)
        self.view.setSortingEnabled(True)
        self.view.sortByColumn(0, Qt.SortOrder.AscendingOrder)
        self.view.setSelectionBehavior(QAbstractItemView.SelectionBehavior.SelectRows)
        self.view.setSelectionMode(QAbstractItemView.SelectionMode.SingleSelection)
        self.view.verticalHeader().hide()
        self.view.setMinimumWidth(160)   # the columns scroll; the picture keeps its width
        # sized to the contents once (and when rows come), not on every edit: ResizeToContents asks every
        # cell again on each change, which cost the GUI thread ~10 ms per edit with 20 events
        self.view.horizontalHeader().setSectionResizeMode(QHeaderView.ResizeMode.Interactive)
        self.view.horizontalHeader().setStretchLastSection(True)
        self.table_model.filled.connect(self.view.resizeColumnsToContents)
        self.view.setStyleSheet("QTableView::item:selected { background: rgb(60, 110, 200); color: white; }")
        self.view.setItemDelegateForColumn(COLUMNS.index("kind"), _ChoiceDelegate(
            {k.value: KIND_LABELS[k] for k in EventKind}, self.view))
        self.view.setItemDelegateForColumn(COLUMNS.index("status"), _ChoiceDelegate(
            {s.value: STATUS_LABELS[s] for s in EventStatus}, self.view))
        self.unverified = QCheckBox("unverified only")
        self.unverified.setToolTip("Show only the events nobody has verified yet: the review queue (N walks it)")
        self.unverified.toggled.connect(self.set_unverified_only)
        self.count = QLabel("")
        legend = QLabel(STATUS_LEGEND_HTML)
        legend.setWordWrap(True)      # a narrow dock column wraps it instead of widening
        legend.setToolTip("How the timeline draws an event's status")
        top = QHBoxLayout()
        top.addWidget(self.unverified)
        top.addWidget(self.count)
        top.addStretch(1)
        lay = QVBoxLayout(self)
        lay.setContentsMargins(2, 2, 2, 2)
        lay.addLayout(top)
        lay.addWidget(self.view, 1)
        lay.addWidget(legend)
        self._selecting = False
        self.view.selectionModel().currentRowChanged.connect(self._row_changed)
        model.event_selected.connect(self.select_event)
        controller.events_changed.connect(self.refresh)
        self.refresh()
        self.view.resizeColumnsToContents()

    def refresh(self) -> None:
        """Re-read the events, keep the selected one selected, update the count."""
        self.table_model.reload()
        v, n = event_counts(self.controller.doc.events)
        self.count.setText(f"{v} of {n} verified")
        self.select_event(self.model.selected_event)

    def set_unverified_only(self, on: bool) -> None:
        self.proxy.beginFilterChange()
        self.proxy.unverified_only = bool(on)
        self.proxy.endFilterChange()
        if self.unverified.isChecked() != bool(on):
            self.unverified.setChecked(bool(on))

    def visible_ids(self) -> list[str]:
        """Event ids in the rows shown, top to bottom."""
        return [self.table_model.event_id(self.proxy.mapToSource(self.proxy.index(r, 0)).row())
                for r in range(self.proxy.rowCount())]

    def select_event(self, event_id: str) -> None:
        """Select the row of ``event_id`` (a selection made in the timeline or by N)."""
        row = self.table_model.row_of(event_id) if event_id else -1
        self._selecting = True
        try:
            if row < 0:
                self.view.clearSelection()
                return
            index = self.proxy.mapFromSource(self.table_model.index(row, 0))
            if index.isValid():
                self.view.selectRow(index.row())
                self.view.scrollTo(index)
        finally:
            self._selecting = False

    def _row_changed(self, current, _previous) -> None:
        if self._selecting or not current.isValid():
            return
        e = self.table_model.rows[self.proxy.mapToSource(current).row()]
        tb = self.model.timebase
        self.model.select_event(e.id, e.start, e.end)
        self.model.set_frame(first_frame_in(e.start, float(tb.fps), tb.n_frames))
