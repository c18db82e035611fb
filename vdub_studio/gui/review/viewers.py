"""The review area: target, dubber and composite side by side, or one comparison view.

Images arrive from :class:`PreviewService` as read-only uint8 arrays and are
shown by ``pg.ImageItem`` (no copy through QImage on the hot path). The
comparison modes are computed in NumPy from the same arrays, so the A/B flip,
wipe and difference views always show exactly the frames being compared.
"""

from __future__ import annotations

import numpy as np
import pyqtgraph as pg
from PySide6.QtCore import Qt, Signal
from PySide6.QtWidgets import QHBoxLayout, QSlider, QVBoxLayout, QWidget

from vdub_studio.core.events import EventKind
from vdub_studio.gui.review.preview import PreviewResult
from vdub_studio.gui.session_access import session_tracks

MODES = ("side_by_side", "composite", "ab", "wipe", "difference")


def wipe(a: np.ndarray, b: np.ndarray, position: float) -> np.ndarray:
    """``a`` left of ``position`` (fraction of the width), ``b`` right of it, with a white seam."""
    out = np.array(b, copy=True)
    x = int(round(np.clip(position, 0.0, 1.0) * out.shape[1]))
    out[:, :x] = a[:, :x]
    if 0 < x < out.shape[1]:
        out[:, x] = 255
    return out


def difference(a: np.ndarray, b: np.ndarray, gain: float = 4.0) -> np.ndarray:
    """Amplified absolute difference of two frames (black where identical)."""
    d = np.abs(a.astype(np.int16) - b.astype(np.int16)).astype(np.float32) * gain
    return np.clip(d, 0, 255).astype(np.uint8)


class FrameView(pg.GraphicsLayoutWidget):
    """One image panel with a title, a landmark overlay and a closure badge."""

    def __init__(self, title: str, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.setBackground((20, 20, 22))
        self.title = self.addLabel(title, row=0, col=0, color="#ddd")
        self.vb = self.addViewBox(row=1, col=0, lockAspect=True, invertY=True, enableMouse=False)
        self.image = pg.ImageItem(axisOrder="row-major")
        self.vb.addItem(self.image)
        self.landmarks = pg.ScatterPlotItem(size=2, pen=None, brush=pg.mkBrush(0, 255, 120, 200))
        self.vb.addItem(self.landmarks)
        self.wire = pg.PlotDataItem(pen=pg.mkPen(255, 255, 255, 70, width=1), connect="pairs")
        self.vb.addItem(self.wire)
        self.mask = pg.ScatterPlotItem(size=4, pen=None)
        self.vb.addItem(self.mask)
        self.badge = pg.TextItem("", color=(255, 255, 255), fill=pg.mkBrush(200, 40, 40, 180), anchor=(0, 0))
        self.vb.addItem(self.badge)
        self.badge.hide()
        self._shape: tuple[int, ...] | None = None

    def set_image(self, img: np.ndarray | None) -> None:
        if img is None:
            self.image.clear()
            return
        # uint8 RGB shown as it is: with levels (0, 255) pyqtgraph rescales every pixel (an identity)
        self.image.setImage(img, autoLevels=False, levels=None)
        if img.shape != self._shape:
            self._shape = img.shape
            self.vb.autoRange(padding=0)

    def set_title(self, text: str) -> None:
        """Change the title (a no-op when unchanged: LabelItem relayouts on every setText)."""
        if text != self.title.text:
            self.title.setText(text, color="#ddd")


class ReviewView(QWidget):
    """Target, dubber and composite viewers following the playhead, in five layouts."""

    mode_changed = Signal(str)

    def __init__(self, session, preview, model, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.setFocusPolicy(Qt.FocusPolicy.StrongFocus)   # a click on the viewers takes the keys (F)
        self.session, self.preview, self.model = session, preview, model
        self.mode = "side_by_side"
        self.show_b = True          # A/B flip: True shows the composite (B)
        self.wipe_position = 0.5
        self.show_landmarks = False
        self.show_mesh = False
        self.show_mask = False
        self.edges: np.ndarray | None = None        #: mesh edges (m, 2), set with the triangles
        self.mask_weights: np.ndarray | None = None  #: per-vertex mouth mask (468,), from the pipeline
        self.last: PreviewResult | None = None
        self.panels = {name: FrameView(name) for name in ("target", "dubber", "composite")}
        outer = QVBoxLayout(self)
        outer.setContentsMargins(0, 0, 0, 0)
        outer.setSpacing(2)
        lay = QHBoxLayout()
        lay.setSpacing(2)
        for p in self.panels.values():
            lay.addWidget(p)
        outer.addLayout(lay, 1)
        #: Where the wipe's seam sits (shown in the wipe layout only): original left, composite right.
        self.wipe_slider = QSlider(Qt.Orientation.Horizontal)
        self.wipe_slider.setRange(0, 1000)
        self.wipe_slider.setValue(int(self.wipe_position * 1000))
        self.wipe_slider.setToolTip("Wipe: original on the left of the seam, composite on the right")
        self.wipe_slider.setFocusPolicy(Qt.FocusPolicy.NoFocus)   # arrow keys stay the transport's
        self.wipe_slider.valueChanged.connect(lambda v: self.set_wipe(v / 1000.0))
        outer.addWidget(self.wipe_slider)
        preview.frame_ready.connect(self.show_result)
        self._requested: int | None = None
        model.playhead_moved.connect(lambda _t: self._playhead_moved())
        self.set_mode("side_by_side")

    def _playhead_moved(self) -> None:
        # the playhead moves several times per frame while playing: ask once per frame
        frame = self.model.frame
        if frame != self._requested or self.last is None or self.last.frame != frame:
            self._requested = frame
            self.preview.request(frame)

    # ------------------------------------------------------------- modes
    def set_mode(self, mode: str) -> None:
        """One of :data:`MODES`."""
        if mode not in MODES:
            raise ValueError(f"unknown review layout {mode!r}; choose one of {', '.join(MODES)}")
        self.mode = mode
        side = mode == "side_by_side"
        self.panels["target"].setVisible(side)
        self.panels["dubber"].setVisible(side)
        self.panels["composite"].setVisible(True)
        self.wipe_slider.setVisible(mode == "wipe")
        self._refresh()
        self.mode_changed.emit(mode)

    def flip(self) -> None:
        """A/B: swap between the original (A) and the composite (B)."""
        self.show_b = not self.show_b
        self._refresh()

    def set_wipe(self, position: float) -> None:
        """Put the wipe's seam at ``position`` (0: all composite, 1: all original) of the width."""
        self.wipe_position = float(np.clip(position, 0.0, 1.0))
        if self.wipe_slider.value() != round(self.wipe_position * 1000):
            self.wipe_slider.blockSignals(True)
            self.wipe_slider.setValue(round(self.wipe_position * 1000))
            self.wipe_slider.blockSignals(False)
        self._refresh()

    def set_landmarks_visible(self, on: bool) -> None:
        self.show_landmarks = on
        self._refresh()

    def set_overlay(self, name: str, on: bool) -> None:
        """Turn an overlay on or off: "landmarks", "mesh" (wire) or "mask" (mouth mask)."""
        if name not in ("landmarks", "mesh", "mask"):
            raise ValueError(f"unknown overlay {name!r}; choose landmarks, mesh or mask")
        setattr(self, f"show_{name}", bool(on))
        if name == "mesh" and on and self.edges is None:
            from vdub_studio.gui.mesh_view import MeshView, mesh_edges

            tri = MeshView._canonical_triangles()
            self.edges = None if tri is None else mesh_edges(np.asarray(tri))
        self._refresh()

    # ----------------------------------------------------------- display
    def show_result(self, r: PreviewResult) -> None:
        """Show the frames of a (latest) preview result."""
        self.last = r
        self._refresh()

    def main_image(self) -> np.ndarray | None:
        """What the big panel shows in the current mode."""
        r = self.last
        if r is None:
            return None
        t, c = r.target, r.composite
        if self.mode in ("side_by_side", "composite") or t is None or c is None:
            return c if c is not None else t
        if self.mode == "ab":
            return c if self.show_b else t
        if self.mode == "wipe":
            return wipe(t, c, self.wipe_position)
        return difference(t, c)

    def _refresh(self) -> None:
        r = self.last
        if r is None:
            return
        comp = self.panels["composite"]
        titles = {"side_by_side": "composite", "composite": "composite",
                  "ab": "B: composite" if self.show_b else "A: original",
                  "wipe": "wipe: original | composite", "difference": "difference x4"}
        comp.set_title(f"{titles[self.mode]}  -  frame {r.frame}")
        comp.set_image(self.main_image())
        if self.mode == "side_by_side":
            self.panels["target"].set_image(r.target)
            self.panels["dubber"].set_image(r.dubber)
        self._overlays(r.frame)

    def closure_state(self, frame: int) -> str:
        """The kind of event the frame lies in ("" outside every event)."""
        s = self.session.timebase.time_of(frame + 0.5)  # the frame's centre
        for e in self.session.project.events:
            if e.start <= s < e.end:
                return e.kind.value
        return ""

    def _overlays(self, frame: int) -> None:
        state = self.closure_state(frame)
        comp = self.panels["composite"]
        badge = {"": "", EventKind.BILABIAL.value: "CLOSED"}.get(state, state.upper())
        if badge != comp.badge.textItem.toPlainText():
            comp.badge.setText(badge)
        comp.badge.setVisible(bool(state))
        pts = None
        track = session_tracks(self.session)["target"]
        wanted = self.show_landmarks or self.show_mesh or self.show_mask
        if wanted and track is not None and frame < track.n_frames and track.valid[frame]:
            pts = np.asarray(track.landmarks[frame, :, :2], dtype=np.float64) + 0.5
        for name in ("target", "composite"):
            panel = self.panels[name]
            if pts is not None and self.show_landmarks:
                panel.landmarks.setData(pts[:, 0], pts[:, 1])
            else:
                panel.landmarks.clear()
            if pts is not None and self.show_mesh and self.edges is not None:
                seg = pts[self.edges.ravel()]
                panel.wire.setData(seg[:, 0], seg[:, 1])
            else:
                panel.wire.setData([], [])
            w = self.mask_weights
            if pts is not None and self.show_mask and w is not None:
                on = w > 0.2
                brushes = [pg.mkBrush(255, 60, 200, int(40 + 160 * v)) for v in w[on]]
                panel.mask.setData(pts[:len(w)][on, 0], pts[:len(w)][on, 1], brush=brushes)
            else:
                panel.mask.clear()

    def keyPressEvent(self, ev) -> None:
        if ev.key() == Qt.Key.Key_F:
            self.flip()
        else:
            super().keyPressEvent(ev)
