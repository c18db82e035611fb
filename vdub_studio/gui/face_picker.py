"""Face picking: which face to follow when a clip shows several (docs/method.md section 1).

:func:`scan_faces` finds the faces in the first frame of the target and the
dubber (``capture.find_faces``, left to right; run it off the GUI thread). The
pre-flight panel shows a :class:`FacePicker` per clip with more than one face:
the frame with numbered boxes; a click on a box chooses that face. The choice
is a :class:`~vdub_studio.core.commands.SetFaceChoiceCommand` (one undo step) that sets
the document's ``target_face`` / ``dubber_face``, an index from the left,
which the capture stage reads; the window then re-analyses.
"""

from __future__ import annotations

import numpy as np
from PySide6.QtCore import QPointF, QRectF, Qt, Signal
from PySide6.QtGui import QColor, QFont, QImage, QPainter, QPen
from PySide6.QtWidgets import QSizePolicy, QWidget

from vdub_studio.capture import find_faces
from vdub_studio.core.commands import FACE_ROLES as ROLES
from vdub_studio.core.errors import VdubError
from vdub_studio.pipeline.editing import EditingSession


def first_frame(session: EditingSession, role: str) -> np.ndarray | None:
    """Frame 0 of the target or dubber clip (None when it cannot be read)."""
    try:
        return np.asarray(session.clip_frame(role, 0))
    except (OSError, VdubError):  # unreadable media: the pre-flight rows say so already
        return None


def default_face_finder(rgb: np.ndarray) -> np.ndarray:
    """``capture.find_faces`` (MediaPipe loads on its first call)."""
    return find_faces(rgb)


def roles_to_scan(session) -> tuple[str, ...]:
    """The clips worth a face search: not tracked yet, or tracked with several faces seen."""
    out = []
    for role in ROLES:
        track = session.target_track if role == "target" else session.dubber_track
        if track is None or (len(track.face_count) and int(np.max(track.face_count)) > 1):
            out.append(role)
    return tuple(out)


def scan_faces(session, finder=default_face_finder, roles: tuple[str, ...] = ROLES) -> dict:
    """``{role: (first frame, boxes (k, 4))}`` for the clips that could be read (slow: use a worker)."""
    out = {}
    for role in roles:
        rgb = first_frame(session, role)
        if rgb is None or rgb.ndim != 3:
            continue
        out[role] = (rgb, np.asarray(finder(np.ascontiguousarray(rgb, dtype=np.uint8)), np.float32).reshape(-1, 4))
    return out


def chosen_index(choice, boxes: np.ndarray) -> int | None:
    """The box a stored choice (an index, or an ``[x, y]`` pixel) points at."""
    if choice is None or not len(boxes):
        return None
    if isinstance(choice, (int, np.integer)):
        return int(choice) if 0 <= int(choice) < len(boxes) else None
    x, y = float(choice[-2]), float(choice[-1])
    inside = [i for i, (x0, y0, x1, y1) in enumerate(boxes) if x0 <= x <= x1 and y0 <= y <= y1]
    return inside[0] if inside else None


class FacePicker(QWidget):
    """The first frame of one clip with numbered face boxes; clicking a box emits ``face_chosen``."""

    face_chosen = Signal(str, int)   #: (role, index from the left)

    def __init__(self, role: str, rgb: np.ndarray, boxes: np.ndarray, chosen: int | None = None,
                 parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.role = role
        self.rgb = np.ascontiguousarray(rgb, dtype=np.uint8)
        self.boxes = np.asarray(boxes, np.float32).reshape(-1, 4)
        self.chosen = chosen
        h, w = self.rgb.shape[:2]
        self._image = QImage(self.rgb.data, w, h, 3 * w, QImage.Format.Format_RGB888).copy()
        self.setMinimumHeight(120)
        self.setSizePolicy(QSizePolicy.Policy.Expanding, QSizePolicy.Policy.Preferred)
        self.setCursor(Qt.CursorShape.PointingHandCursor)
        self.setToolTip(f"Click the face to dub in the {role} clip")

    def heightForWidth(self, width: int) -> int:
        h, w = self.rgb.shape[:2]
        return int(width * h / w)

    def hasHeightForWidth(self) -> bool:
        return True

    def _rect(self) -> QRectF:
        """Where the image is drawn (aspect kept, centred)."""
        h, w = self.rgb.shape[:2]
        s = min(self.width() / w, self.height() / h)
        return QRectF((self.width() - w * s) / 2, (self.height() - h * s) / 2, w * s, h * s)

    def widget_point(self, x: float, y: float) -> QPointF:
        """The widget position of image pixel (x, y)."""
        r = self._rect()
        s = r.width() / self.rgb.shape[1]
        return QPointF(r.left() + x * s, r.top() + y * s)

    def image_point(self, p: QPointF) -> tuple[float, float]:
        """The image pixel under widget position ``p``."""
        r = self._rect()
        s = r.width() / self.rgb.shape[1]
        return (p.x() - r.left()) / s, (p.y() - r.top()) / s

    def box_at(self, x: float, y: float) -> int | None:
        """The face box containing image pixel (x, y); the nearest centre when none does."""
        if not len(self.boxes):
            return None
        inside = [i for i, (x0, y0, x1, y1) in enumerate(self.boxes) if x0 <= x <= x1 and y0 <= y <= y1]
        if inside:
            return inside[0]
        c = (self.boxes[:, :2] + self.boxes[:, 2:]) / 2
        return int(np.argmin(np.hypot(c[:, 0] - x, c[:, 1] - y)))

    def mousePressEvent(self, ev) -> None:
        if ev.button() == Qt.MouseButton.LeftButton:
            i = self.box_at(*self.image_point(ev.position()))
            if i is not None:
                self.chosen = i
                self.update()
                self.face_chosen.emit(self.role, i)
        super().mousePressEvent(ev)

    def paintEvent(self, ev) -> None:
        p = QPainter(self)
        p.setRenderHint(QPainter.RenderHint.Antialiasing)
        r = self._rect()
        p.drawImage(r, self._image)
        s = r.width() / self.rgb.shape[1]
        font = QFont(self.font())
        font.setBold(True)
        font.setPointSizeF(max(font.pointSizeF(), 10.0))
        p.setFont(font)
        for i, (x0, y0, x1, y1) in enumerate(self.boxes):
            colour = QColor(255, 170, 40) if i == self.chosen else QColor(120, 200, 255)
            p.setPen(QPen(colour, 3 if i == self.chosen else 2))
            box = QRectF(r.left() + x0 * s, r.top() + y0 * s, (x1 - x0) * s, (y1 - y0) * s)
            p.drawRect(box)
            tag = QRectF(box.left(), box.top() - 20, 26, 20) if box.top() > r.top() + 20 else \
                QRectF(box.left(), box.top(), 26, 20)
            p.fillRect(tag, colour)
            p.setPen(QColor(20, 20, 20))
            p.drawText(tag, Qt.AlignmentFlag.AlignCenter, str(i + 1))
        p.end()
