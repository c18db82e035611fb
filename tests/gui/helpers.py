"""Mouse helpers that drive pyqtgraph scenes like a user (pyqtgraph's ui_testing pattern)."""

from __future__ import annotations

from PySide6.QtCore import QEvent, QPoint, QPointF, Qt
from PySide6.QtGui import QMouseEvent
from PySide6.QtWidgets import QApplication

LEFT = Qt.MouseButton.LeftButton


def view_point(widget, plot, x: float, y: float) -> QPointF:
    """Viewport position of data point (x, y) of ``plot`` in a GraphicsView ``widget``."""
    scene = plot.getViewBox().mapViewToScene(QPointF(x, y))
    return QPointF(widget.mapFromScene(scene))


def _send(widget, kind, pos: QPointF, button, buttons) -> None:
    vp = widget.viewport()
    glob = QPointF(vp.mapToGlobal(QPoint(int(pos.x()), int(pos.y()))))
    ev = QMouseEvent(kind, pos, glob, button, buttons, Qt.KeyboardModifier.NoModifier)
    QApplication.sendEvent(vp, ev)


def drag(widget, a: QPointF, b: QPointF, steps: int = 5) -> None:
    """Press at ``a``, move in ``steps`` to ``b`` and release."""
    _send(widget, QEvent.Type.MouseButtonPress, a, LEFT, LEFT)
    for i in range(1, steps + 1):
        p = a + (b - a) * (i / steps)
        _send(widget, QEvent.Type.MouseMove, p, Qt.MouseButton.NoButton, LEFT)
    _send(widget, QEvent.Type.MouseButtonRelease, b, LEFT, Qt.MouseButton.NoButton)


def click(widget, p: QPointF, double: bool = False) -> None:
    """A left click (or double click) at ``p``."""
    _send(widget, QEvent.Type.MouseButtonPress, p, LEFT, LEFT)
    _send(widget, QEvent.Type.MouseButtonRelease, p, LEFT, Qt.MouseButton.NoButton)
    if double:
        _send(widget, QEvent.Type.MouseButtonDblClick, p, LEFT, LEFT)
        _send(widget, QEvent.Type.MouseButtonRelease, p, LEFT, Qt.MouseButton.NoButton)
