"""The curves panel: per mouth blendshape, the dubber's raw, transferred and final curves.

Gains, the global expressiveness and key-framed overrides are edited here,
always through commands. Keys are dragged vertically (their frame is their
identity); double-click adds a key, Shift+click removes one. The retrieved
index i(t) and the energy terms are shown below when the pipeline has them.
"""

from __future__ import annotations

import numpy as np
import pyqtgraph as pg
from PySide6.QtCore import QObject, Qt, Signal
from PySide6.QtWidgets import (QDoubleSpinBox, QFormLayout, QHBoxLayout, QListWidget, QSplitter, QVBoxLayout,
                               QWidget)

from vdub_studio.core.commands import SetCurveKeyCommand, SetGainCommand, SetParamCommand, curve_keys
from vdub_studio.core.performance import ARKIT_NAMES, MOUTH_NAMES
from vdub_studio.gui.timeline.items import TierViewBox
from vdub_studio.gui.undo import GestureClock
from vdub_studio.pipeline.editing import CurveTables, EditingSession

#: Left axis width of the three plots (px): energies reach thousands, and the x axes must line up.
AXIS_WIDTH = 62

CURVE_PENS = {"raw": (150, 150, 150), "transferred": (90, 170, 255), "final": (255, 200, 60)}


def curve_table(tables: CurveTables | None) -> dict[str, tuple[tuple[str, ...], np.ndarray]]:
    """``{"raw"|"transferred"|"final": (names, (n, k) array)}`` of a motion's curves (empty before one)."""
    if tables is None:
        return {}
    return {"raw": (tables.names, np.asarray(tables.raw)), "transferred": (tables.names, np.asarray(tables.corrected)),
            "final": (tables.names, np.asarray(tables.final))}


def curve_extras(tables: CurveTables | None) -> tuple[np.ndarray | None, dict[str, np.ndarray]]:
    """The retrieved index i(t) and the per-frame energy terms, when available."""
    if tables is None:
        return None, {}
    index = None if tables.index is None else np.asarray(tables.index)
    return index, {k: np.asarray(v) for k, v in (tables.energy or {}).items()}


class CurveKeyItem(pg.TargetItem):
    """One override key: drag it up or down; the change is requested when the drag ends."""

    def __init__(self, frame: int, value: float, x: float, emitter: "CurveKeySignals") -> None:
        super().__init__(pos=(x, value), size=9, symbol="o", movable=True,
                         pen=pg.mkPen(255, 120, 40), brush=pg.mkBrush(255, 120, 40, 160))
        self.frame, self.value, self._emitter = frame, value, emitter

    def mouseDragEvent(self, ev) -> None:
        if ev.button() != Qt.MouseButton.LeftButton:
            ev.ignore()
            return
        ev.accept()
        y = float(np.clip(self.mapToParent(ev.pos()).y(), 0.0, 1.0))
        self.setPos(self.pos().x(), y)
        if ev.isFinish():
            self._emitter.key_set_requested.emit(self.frame, y)

    def mouseClickEvent(self, ev) -> None:
        if ev.button() == Qt.MouseButton.LeftButton and ev.modifiers() & Qt.KeyboardModifier.ShiftModifier:
            ev.accept()
            self._emitter.key_delete_requested.emit(self.frame)
        else:
            ev.ignore()


class CurveKeySignals(QObject):
    """Signals of the key items of the shown curve."""

    key_set_requested = Signal(int, float)
    key_delete_requested = Signal(int)


class CurvesPanel(QWidget):
    """Curves of one mouth blendshape at a time, with its gain and overrides."""

    curve_selected = Signal(str)

    def __init__(self, session: EditingSession, controller, model, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.session, self.controller, self.model = session, controller, model
        self.doc = controller.doc
        self.tables: CurveTables | None = None   # until the motion view arrives (the window fetches it)
        self.names = QListWidget()
        self.names.addItems(list(MOUTH_NAMES))
        self.names.setMaximumWidth(170)
        self.gain = QDoubleSpinBox(minimum=0.0, maximum=3.0, singleStep=0.05, decimals=2)
        self.gain.setToolTip("Scale of this curve's motion around the rest pose (1 = as captured).")
        self.expressiveness = QDoubleSpinBox(minimum=0.0, maximum=3.0, singleStep=0.05, decimals=2)
        self.expressiveness.setToolTip("Global scale of the transferred mouth motion (all curves).")
        self.gestures = GestureClock()  # a burst of arrow steps is one undo step
        for spin in (self.gain, self.expressiveness):  # a typed value is one edit (Enter or leaving the field)
            spin.setKeyboardTracking(False)
            spin.editingFinished.connect(self.gestures.end)
        self.graphics = pg.GraphicsLayoutWidget()
        self.graphics.setBackground((30, 30, 34))
        self.graphics.setMinimumHeight(120)
        self.vb = TierViewBox()
        self.plot = self.graphics.addPlot(row=0, col=0, viewBox=self.vb)
        self.plot.setYRange(0, 1, padding=0.02)
        self.plot.addLegend(offset=(-5, 5))
        self.plot.getAxis("left").setWidth(AXIS_WIDTH)
        self.lines = {w: self.plot.plot([], [], pen=pg.mkPen(c, width=1.5), name=w) for w, c in CURVE_PENS.items()}
        self.playhead = pg.InfiniteLine(0.0, angle=90, pen=pg.mkPen((255, 80, 80)))
        self.plot.addItem(self.playhead, ignoreBounds=True)
        self.index_plot = self.graphics.addPlot(row=1, col=0)
        self.index_plot.setLabel("left", "i(t)")
        self.index_plot.setXLink(self.plot)
        self.index_plot.getAxis("left").setWidth(AXIS_WIDTH)
        self.energy_plot = self.graphics.addPlot(row=2, col=0)
        self.energy_plot.setLabel("left", "energy")
        self.energy_plot.addLegend(offset=(-5, 1), colCount=3)   # one row: the plot is low
        self.energy_plot.setXLink(self.plot)
        self.energy_plot.getAxis("left").setWidth(AXIS_WIDTH)
        self.graphics.ci.layout.setRowStretchFactor(0, 3)
        self.plot.setLimits(xMin=0.0, xMax=max(model.duration, 1e-3))
        self.key_signals = CurveKeySignals(self)
        self.key_items: list[CurveKeyItem] = []

        form = QFormLayout()
        form.addRow("gain", self.gain)
        form.addRow("expressiveness", self.expressiveness)
        left = QWidget()
        lv = QVBoxLayout(left)
        lv.setContentsMargins(0, 0, 0, 0)
        lv.addWidget(self.names)
        lv.addLayout(form)
        split = QSplitter()
        split.addWidget(left)
        split.addWidget(self.graphics)
        split.setStretchFactor(1, 1)
        QHBoxLayout(self).addWidget(split)

        self.names.currentTextChanged.connect(self.show_curve)
        self.gain.valueChanged.connect(self._gain_edited)
        self.expressiveness.valueChanged.connect(
            lambda v: self._push(SetParamCommand("expressiveness", float(v),
                                                 gesture=self.gestures.token("expressiveness"))))
        self.vb.double_clicked.connect(self._add_key_at)
        self.key_signals.key_set_requested.connect(
            lambda f, v: self._push(SetCurveKeyCommand(self.current, f, float(np.clip(v, 0, 1)))))
        self.key_signals.key_delete_requested.connect(lambda f: self._push(SetCurveKeyCommand(self.current, f, None)))
        controller.curves_changed.connect(self.refresh)
        controller.params_changed.connect(self.refresh)
        model.playhead_moved.connect(self.playhead.setValue)
        # the curves show the same span as the timeline
        model.window_changed.connect(lambda a, b: self.plot.setXRange(a, b, padding=0))
        self._updating = False
        self.names.setCurrentRow(max(list(MOUTH_NAMES).index("jawOpen"), 0))
        self.show_extras()

    @property
    def current(self) -> str:
        return self.names.currentItem().text() if self.names.currentItem() else "jawOpen"

    def _push(self, cmd) -> None:
        if not self._updating:
            self.controller.push(cmd)

    def _gain_edited(self, v: float) -> None:
        self._push(SetGainCommand(self.current, float(v), gesture=self.gestures.token(("gain", self.current))))

    def _add_key_at(self, x: float) -> None:
        frame = self.model.timebase.frame_at(x)
        table = curve_table(self.tables)
        names, arr = table.get("final", (ARKIT_NAMES, None))
        value = float(arr[frame, names.index(self.current)]) if arr is not None and self.current in names else 0.0
        self._push(SetCurveKeyCommand(self.current, frame, float(np.clip(value, 0.0, 1.0))))

    def set_tables(self, tables: CurveTables | None) -> None:
        """New curves from the pipeline (after analysis or an edit); re-plot."""
        self.tables = tables
        self.show_curve(self.current)
        self.show_extras()

    def show_curve(self, name: str) -> None:
        """Plot the three curves and the override keys of ``name``."""
        if not name:
            return
        t = self.model.timebase.times()
        for which, line in self.lines.items():
            names, arr = curve_table(self.tables).get(which, ((), None))
            if arr is not None and name in names and len(arr):
                n = min(len(arr), len(t))
                line.setData(t[:n], arr[:n, names.index(name)])
            else:
                line.setData([], [])
        self.refresh()
        self.curve_selected.emit(name)

    def refresh(self) -> None:
        """Re-read gain, expressiveness and keys after a command (or undo)."""
        self._updating = True
        try:
            self.gain.setValue(float(self.doc.gains.get(self.current, 1.0)))
            self.expressiveness.setValue(float(self.doc.project.params.expressiveness))
        finally:
            self._updating = False
        for item in self.key_items:
            self.plot.removeItem(item)
        fps = float(self.model.timebase.fps)
        self.key_items = [CurveKeyItem(f, v, f / fps, self.key_signals) for f, v in curve_keys(self.doc.project, self.current)]
        for item in self.key_items:
            self.plot.addItem(item)

    def show_extras(self) -> None:
        """Plot i(t) and the energy terms (hidden when the pipeline has not computed them).

        The plot items are made once and updated with ``setData``: rebuilding them
        (and the legend) on every motion refresh stalled the event loop.
        """
        index, energy = curve_extras(self.tables)
        t = self.model.timebase.times()
        self.index_plot.setVisible(index is not None)
        self.energy_plot.setVisible(bool(energy))
        if index is not None:
            if getattr(self, "_index_line", None) is None:
                self._index_line = self.index_plot.plot([], [], pen=pg.mkPen(120, 220, 160), stepMode=None)
            n = min(len(index), len(t))
            self._index_line.setData(t[:n], index[:n])
        lines = getattr(self, "_energy_lines", None)
        if lines is None:
            lines = self._energy_lines = {}
        colours = [(255, 120, 120), (120, 200, 255), (240, 240, 120)]
        for (k, v), c in zip(energy.items(), colours * 3):
            if k not in lines:
                lines[k] = self.energy_plot.plot([], [], pen=pg.mkPen(c), name=k)
            n = min(len(v), len(t))
            lines[k].setData(t[:n], v[:n])
        for k in set(lines) - set(energy):
            lines[k].setData([], [])
