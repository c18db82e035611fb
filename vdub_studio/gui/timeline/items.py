"""Graphics items of the timeline tiers.

Items never change the model: a boundary previews its position while it is
dragged and asks for the move once, when the drag finishes (pyqtgraph's
``mouseDragEvent`` with ``isStart``/``isFinish``).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pyqtgraph as pg
from PySide6.QtCore import QObject, QRectF, Qt, Signal
from PySide6.QtGui import QBrush, QColor, QFont, QFontMetrics, QPainter, QPen

from vdub_studio.core.events import EventKind, EventStatus, LipEvent

KIND_COLOURS = {
    EventKind.BILABIAL: QColor(220, 80, 60, 110),
    EventKind.LABIODENTAL: QColor(70, 140, 220, 110),
    EventKind.ROUNDING: QColor(150, 90, 200, 110),
    EventKind.MIX: QColor(120, 200, 120, 90),
}
STATUS_PENS = {
    EventStatus.AUTOMATIC: (QColor(200, 200, 200), Qt.PenStyle.DashLine, 1),
    EventStatus.EDITED: (QColor(250, 210, 90), Qt.PenStyle.SolidLine, 2),
    EventStatus.VERIFIED: (QColor(90, 220, 120), Qt.PenStyle.SolidLine, 3),
}


class TierViewBox(pg.ViewBox):
    """A tier's view box: x zooms and pans, y is a fixed band; clicks become signals."""

    clicked = Signal(float)
    double_clicked = Signal(float)
    span_dragged = Signal(float, float)   #: (anchor, current) while selecting

    def __init__(self, *, select_by_drag: bool = False, **kw) -> None:
        super().__init__(enableMenu=False, **kw)
        self.setMouseEnabled(x=True, y=False)
        self.select_by_drag = select_by_drag
        self._anchor = 0.0

    def mouseDragEvent(self, ev, axis=None) -> None:
        """On the audio tiers a left drag selects a span (Praat); elsewhere it pans."""
        if not self.select_by_drag or ev.button() != Qt.MouseButton.LeftButton:
            return super().mouseDragEvent(ev, axis)
        ev.accept()
        x = self.mapSceneToView(ev.scenePos()).x()
        if ev.isStart():
            self._anchor = self.mapSceneToView(ev.buttonDownScenePos()).x()
        self.span_dragged.emit(float(self._anchor), float(x))

    def wheelEvent(self, ev, axis=None) -> None:
        """Wheel zooms (pyqtgraph's own); Shift+wheel scrolls along time instead."""
        if ev.modifiers() & Qt.KeyboardModifier.ShiftModifier:
            delta = ev.delta() if hasattr(ev, "delta") else ev.angleDelta().y()
            lo, hi = self.viewRange()[0]
            self.translateBy(x=-(delta / 120.0) * 0.1 * (hi - lo))
            ev.accept()
            return
        super().wheelEvent(ev, axis)

    def mouseClickEvent(self, ev) -> None:
        if ev.button() != Qt.MouseButton.LeftButton:
            return super().mouseClickEvent(ev)
        x = self.mapSceneToView(ev.scenePos()).x()
        ev.accept()
        (self.double_clicked if ev.double() else self.clicked).emit(float(x))


class RulerAxisItem(pg.AxisItem):
    """The time ruler under the tiers: a click puts the playhead on a frame, a drag scrubs.

    Labels are the model's time display (timecode, frames or seconds) through
    ``formatter``; pyqtgraph's own drag on an axis (a pan) is replaced.
    """

    def __init__(self, *, on_scrub: Callable[[float], None], formatter: Callable[[float], str] | None = None) -> None:
        super().__init__("bottom")
        self.on_scrub = on_scrub
        self.formatter = formatter

    def tickStrings(self, values, scale, spacing):
        if self.formatter is None:
            return super().tickStrings(values, scale, spacing)
        return [self.formatter(v) for v in values]

    def _time(self, ev) -> float | None:
        vb = self.linkedView()
        return None if vb is None else float(vb.mapSceneToView(ev.scenePos()).x())

    def mouseClickEvent(self, ev) -> None:
        if ev.button() != Qt.MouseButton.LeftButton:
            ev.ignore()
            return
        ev.accept()
        t = self._time(ev)
        if t is not None:
            self.on_scrub(t)

    def mouseDragEvent(self, ev) -> None:
        if ev.button() != Qt.MouseButton.LeftButton:
            ev.ignore()
            return
        ev.accept()
        t = self._time(ev)
        if t is not None:
            self.on_scrub(t)


class BoundaryItem(pg.InfiniteLine):
    """One draggable edge of a lip event, clamped between its neighbours and snapped to frames."""

    def __init__(self, event_id: str, edge: str, pos: float, *, bounds: tuple[float, float],
                 snap: Callable[[float], float], emitter: "BoundarySignals") -> None:
        super().__init__(pos=pos, angle=90, movable=True,
                         pen=pg.mkPen(QColor(255, 255, 255), width=2),
                         hoverPen=pg.mkPen(QColor(255, 230, 0), width=3))
        self.event_id, self.edge = event_id, edge
        self.bounds = bounds
        self._snap = snap
        self._emitter = emitter
        self._origin = pos
        self._offset = 0.0
        self.setZValue(10)

    def target(self, x: float) -> float:
        """Where a drag to ``x`` lands: snapped, then clamped."""
        lo, hi = self.bounds
        return min(max(self._snap(x), lo), hi)

    def mouseDragEvent(self, ev) -> None:
        if ev.button() != Qt.MouseButton.LeftButton:
            ev.ignore()
            return
        ev.accept()
        x = self.mapToParent(ev.pos()).x()
        if ev.isStart():
            self.moving = True
            self._origin = self.value()
            self._offset = self._origin - self.mapToParent(ev.buttonDownPos()).x()
        if not self.moving:
            return
        t = self.target(x + self._offset)
        self.setValue(t)
        self._emitter.boundary_previewed.emit(self.event_id, self.edge, t)
        if ev.isFinish():
            self.moving = False
            if abs(t - self._origin) > 1e-9:
                self._emitter.boundary_move_requested.emit(self.event_id, self.edge, t)

    def mouseClickEvent(self, ev) -> None:
        if ev.button() == Qt.MouseButton.LeftButton:
            ev.accept()
            self._emitter.boundary_clicked.emit(self.event_id, self.edge, float(self.value()))
        else:
            super().mouseClickEvent(ev)


class BoundarySignals(QObject):
    """Signals shared by all boundaries of a tier (items themselves stay light)."""

    boundary_previewed = Signal(str, str, float)
    boundary_move_requested = Signal(str, str, float)
    boundary_clicked = Signal(str, str, float)


LABEL_COLOUR = QColor(235, 235, 235)


def _label_font() -> QFont:
    font = QFont()
    font.setPointSizeF(8.0)
    return font


def paint_label(p: QPainter, rect: QRectF, text: str, font: QFont, colour: QColor = LABEL_COLOUR) -> None:
    """Draw ``text`` centred in the data rectangle ``rect``, in screen pixels, elided to fit it.

    The label is drawn in device coordinates (so it does not stretch with the
    zoom) and never spills past its interval: what does not fit ends in an
    ellipsis, and an interval narrower than a few pixels shows none.
    """
    if not text:
        return
    dev = p.transform().mapRect(rect)
    width = int(dev.width()) - 4
    if width < 6:
        return
    p.save()
    p.resetTransform()
    p.setFont(font)
    shown = QFontMetrics(font).elidedText(text, Qt.TextElideMode.ElideRight, width)
    if shown:
        p.setPen(colour)
        p.drawText(dev, Qt.AlignmentFlag.AlignCenter, shown)
    p.restore()


class IntervalItem(pg.GraphicsObject):
    """A filled interval with a label, in data coordinates of a band ``[0, 1]`` in y."""

    def __init__(self, start: float, end: float, label: str, brush: QColor, pen: QPen | None = None) -> None:
        super().__init__()
        self.start, self.end = start, end
        self.label = label
        self._brush = QBrush(brush)
        self._pen = pen or pg.mkPen(QColor(160, 160, 160))
        self._pen.setCosmetic(True)
        self._font = _label_font()

    def boundingRect(self) -> QRectF:
        return QRectF(self.start, 0.05, self.end - self.start, 0.9)

    def paint(self, p: QPainter, *args) -> None:
        p.setPen(self._pen)
        p.setBrush(self._brush)
        rect = self.boundingRect()
        p.drawRect(rect)
        paint_label(p, rect, self.label, self._font)


class SegmentTierItem(pg.GraphicsObject):
    """All intervals of one read-only tier (words or phones) in one item.

    One item paints every visible interval and its label, so a long shot's
    hundreds of phones cost one ``addItem`` instead of one item each.
    """

    def __init__(self, brush: QColor, pen: QPen | None = None) -> None:
        super().__init__()
        self._brush = QBrush(brush)
        self._pen = pen or pg.mkPen(QColor(160, 160, 160))
        self._pen.setCosmetic(True)
        self._font = _label_font()
        self.set_segments([])

    def set_segments(self, segments: list[tuple[float, float, str]]) -> None:
        """Replace the intervals: ``(start, end, label)`` sorted by start; empty labels are skipped."""
        kept = sorted((float(a), float(b), str(lab)) for a, b, lab in segments if lab)
        self.prepareGeometryChange()
        self.segments = kept
        self._starts = np.array([a for a, _, _ in kept], dtype=np.float64)
        self._ends = np.array([b for _, b, _ in kept], dtype=np.float64)
        self.update()

    def boundingRect(self) -> QRectF:
        if not self.segments:
            return QRectF()
        lo, hi = float(self._starts[0]), float(self._ends.max())
        return QRectF(lo, 0.05, hi - lo, 0.9)

    def visible(self, x0: float, x1: float) -> range:
        """Indices of the intervals that overlap ``[x0, x1]``."""
        first = int(np.searchsorted(np.maximum.accumulate(self._ends), x0, side="left")) if self.segments else 0
        last = int(np.searchsorted(self._starts, x1, side="right"))
        return range(first, last)

    def paint(self, p: QPainter, option, *args) -> None:
        if not self.segments:
            return
        vb = self.getViewBox()
        x0, x1 = vb.viewRange()[0] if vb is not None else (self._starts[0], self._ends.max())
        p.setPen(self._pen)
        p.setBrush(self._brush)
        for i in self.visible(x0, x1):
            a, b, lab = self.segments[i]
            rect = QRectF(a, 0.05, b - a, 0.9)
            p.drawRect(rect)
            paint_label(p, rect, lab, self._font)


class EventItem(IntervalItem):
    """A lip event: colour by kind; status by style (hatched automatic, solid edited, ticked verified).

    The three statuses differ in fill *and* outline so they read apart at a
    glance (and without colour vision); the selected event gets a white frame.
    """

    def __init__(self, event: LipEvent, on_click: Callable[[str], None]) -> None:
        super().__init__(event.start, event.end, "", KIND_COLOURS[event.kind])
        self.event_id = event.id
        self._on_click = on_click
        self.selected = False
        self.status = event.status
        self._select_pen = pg.mkPen(QColor(255, 255, 255), width=3)
        self._select_pen.setCosmetic(True)
        self.set_event(event)

    def set_event(self, event: LipEvent) -> None:
        """Show ``event`` (same id) after an edit, in place: no item is added or removed."""
        colour, style, width = STATUS_PENS[event.status]
        self._pen = pg.mkPen(colour, width=width, style=style)
        self._pen.setCosmetic(True)
        self.status = event.status
        label = event.label.split(" ")[0] if event.label else event.kind.value[:3]
        tick = "\u2713 " if event.status is EventStatus.VERIFIED else ""
        self.label = f"{tick}{label} [{event.source.value[:3]}]"
        self.setToolTip(f"{event.kind.value}, {event.status.value}, from {event.source.value}"
                        + (f": {event.label}" if event.label else ""))
        self._base = KIND_COLOURS[event.kind]
        if (event.start, event.end) != (self.start, self.end):
            self.prepareGeometryChange()
            self.start, self.end = event.start, event.end
        self.set_selected(self.selected)

    def preview(self, edge: str, t: float) -> None:
        """Follow a boundary being dragged (the event itself changes only when the drag ends)."""
        a, b = (t, self.end) if edge == "start" else (self.start, t)
        if b > a and (a, b) != (self.start, self.end):
            self.prepareGeometryChange()
            self.start, self.end = a, b
            self.update()

    def set_selected(self, on: bool) -> None:
        """Highlight the selected event."""
        self.selected = on
        c = QColor(self._base)
        c.setAlpha(230 if on else (70 if self.status is EventStatus.AUTOMATIC else 150))
        self._brush = QBrush(c)
        self.update()

    def paint(self, p: QPainter, *args) -> None:
        rect = self.boundingRect()
        p.setPen(self._pen)
        p.setBrush(self._brush)
        p.drawRect(rect)
        if self.status is EventStatus.AUTOMATIC and not self.selected:
            hatch = QBrush(QColor(255, 255, 255, 90), Qt.BrushStyle.BDiagPattern)
            hatch.setTransform(p.transform().inverted()[0])   # the hatch in screen pixels, not seconds
            p.setPen(Qt.PenStyle.NoPen)
            p.setBrush(hatch)
            p.drawRect(rect)
        if self.selected:
            p.setPen(self._select_pen)
            p.setBrush(Qt.BrushStyle.NoBrush)
            p.drawRect(rect)
        paint_label(p, rect, self.label, self._font)

    def mouseClickEvent(self, ev) -> None:
        if ev.button() == Qt.MouseButton.LeftButton and not ev.double():
            ev.accept()
            self._on_click(self.event_id)
        else:
            ev.ignore()
