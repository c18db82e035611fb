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
from PySide6.QtWidgets import QHBoxLayout, QLabel, QSizePolicy, QSlider, QVBoxLayout, QWidget

from vdub_studio.core.events import EventKind
from vdub_studio.gui.review.framing import (MOUTH_SPAN, absolute_view, image_anchor, mouth_anchor,
                                            relative_view)
from vdub_studio.gui.review.preview import PreviewResult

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


class FrameView(QWidget):
    """One image panel: a title bar (with the event badge) over a zoomable view box.

    The title is a plain label outside the graphics scene, elided to the
    panel's width, and the panel ignores its size hint: three panels always
    share the width equally and each image is scaled to fit, never cropped.
    """

    def __init__(self, title: str, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.setSizePolicy(QSizePolicy.Policy.Ignored, QSizePolicy.Policy.Ignored)
        self.title = _ElidedLabel(title)
        self.title.setStyleSheet("color: #ddd; background: #141416; padding: 1px 4px")
        #: The lip event under the playhead ("CLOSED", "LABIODENTAL", ...), beside the title.
        self.badge = QLabel("")
        self.badge.setStyleSheet("color: white; background: rgb(200, 40, 40); padding: 1px 6px; font-weight: bold")
        self.badge.hide()
        bar = QHBoxLayout()
        bar.setContentsMargins(0, 0, 0, 0)
        bar.setSpacing(0)
        bar.addWidget(self.title, 1)
        bar.addWidget(self.badge)
        self.view = pg.GraphicsView()
        self.view.setBackground((20, 20, 22))
        self.view.setSizePolicy(QSizePolicy.Policy.Ignored, QSizePolicy.Policy.Ignored)
        self.vb = pg.ViewBox(lockAspect=True, invertY=True, enableMouse=True, enableMenu=False)
        self.view.setCentralItem(self.vb)
        lay = QVBoxLayout(self)
        lay.setContentsMargins(0, 0, 0, 0)
        lay.setSpacing(0)
        lay.addLayout(bar)
        lay.addWidget(self.view, 1)
        self.image = pg.ImageItem(axisOrder="row-major")
        self.vb.addItem(self.image)
        self.landmarks = pg.ScatterPlotItem(size=2, pen=None, brush=pg.mkBrush(0, 255, 120, 200))
        self.vb.addItem(self.landmarks)
        self.wire = pg.PlotDataItem(pen=pg.mkPen(255, 255, 255, 70, width=1), connect="pairs")
        self.vb.addItem(self.wire)
        self.mask = pg.ScatterPlotItem(size=4, pen=None)
        self.vb.addItem(self.mask)
        self._shape: tuple[int, ...] | None = None
        #: Called after the view box was resized (the review area re-applies its zoom).
        self.on_resized = None
        self.vb.sigResized.connect(lambda _vb: self.on_resized and self.on_resized())

    def set_image(self, img: np.ndarray | None) -> None:
        if img is None:
            self.image.clear()
            return
        # uint8 RGB shown as it is: with levels (0, 255) pyqtgraph rescales every pixel (an identity)
        self.image.setImage(img, autoLevels=False, levels=None)
        if img.shape != self._shape:
            self._shape = img.shape
            if self.on_resized is not None:
                self.on_resized()
            else:
                self.vb.autoRange(padding=0)

    def image_size(self) -> tuple[int, int] | None:
        """(width, height) of the image shown, in pixels (None before the first one)."""
        return None if self._shape is None else (int(self._shape[1]), int(self._shape[0]))

    def set_title(self, text: str) -> None:
        """Change the title (the label elides it to the panel's width)."""
        self.title.set_full_text(text)

    def show_view(self, cx: float, cy: float, span: float) -> None:
        """Show ``span`` image pixels across, centred on (cx, cy) (the height follows the panel's aspect)."""
        w, h = max(self.vb.width(), 1.0), max(self.vb.height(), 1.0)
        sy = span * h / w
        self.vb.setRange(xRange=(cx - span / 2, cx + span / 2), yRange=(cy - sy / 2, cy + sy / 2), padding=0)

    def view_rect(self) -> tuple[float, float, float]:
        """(centre x, centre y, span across) of what the view box shows, in image pixels."""
        (x0, x1), (y0, y1) = self.vb.viewRange()
        return (x0 + x1) / 2, (y0 + y1) / 2, x1 - x0

    def screen_px_per_image_px(self) -> float:
        """How many screen pixels one image pixel covers now (1.0 at 1:1)."""
        return self.vb.width() / max(self.view_rect()[2], 1e-9)


class _ElidedLabel(QLabel):
    """A one-line label that shows what fits and puts the whole text in its tooltip."""

    def __init__(self, text: str = "") -> None:
        super().__init__()
        self.setSizePolicy(QSizePolicy.Policy.Ignored, QSizePolicy.Policy.Fixed)
        self.set_full_text(text)

    def set_full_text(self, text: str) -> None:
        if text != getattr(self, "full_text", None):
            self.full_text = text
            self.setToolTip(text)
            self._elide()

    def resizeEvent(self, ev) -> None:
        super().resizeEvent(ev)
        self._elide()

    def _elide(self) -> None:
        width = max(self.width() - 8, 10)
        self.setText(self.fontMetrics().elidedText(self.full_text, Qt.TextElideMode.ElideRight, width))


class ReviewView(QWidget):
    """Target, dubber and composite viewers following the playhead, in five layouts."""

    mode_changed = Signal(str)
    zoom_changed = Signal(str)   #: the zoom mode: "fit", "mouth" or "manual"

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
        #: "fit" (whole frame), "mouth" (follows the tracked mouth) or "manual" (a wheel zoom or a preset)
        self.zoom_mode = "fit"
        self._zoom_rel: tuple[float, float, float] | None = None   #: the manual view, in anchor units
        self._syncing = False
        for name, p in self.panels.items():
            p.on_resized = self._apply_zoom
            p.vb.sigRangeChangedManually.connect(lambda _mask, n=name: self._panel_zoomed(n))
        outer = QVBoxLayout(self)
        outer.setContentsMargins(0, 0, 0, 0)
        outer.setSpacing(2)
        lay = QHBoxLayout()
        lay.setSpacing(2)
        for p in self.panels.values():
            lay.addWidget(p, 1)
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
        self._apply_zoom()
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
        if self.zoom_mode == "mouth":
            self._apply_zoom()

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
        if badge != comp.badge.text():
            comp.badge.setText(badge)
        # the badge says what the composite enforces: not over the original (A of the A/B flip)
        comp.badge.setVisible(bool(state) and not (self.mode == "ab" and not self.show_b))
        pts = None
        track = self.session.target_track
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

    # -------------------------------------------------------------- zoom
    def _visible_panels(self) -> list[str]:
        return [n for n, p in self.panels.items() if not p.isHidden() and p.image_size() is not None]

    def _anchors(self, names: list[str]) -> dict[str, tuple[float, float, float]]:
        """Each panel's anchor: the tracked mouth when every panel has one this frame, else the image."""
        frame = self.last.frame if self.last is not None else self.model.frame
        mouths = {}
        for n in names:
            if n == "dubber":
                mouths[n] = mouth_anchor(self.session.dubber_track, self.session.dubber_index(frame))
            else:
                mouths[n] = mouth_anchor(self.session.target_track, frame)
        if names and all(m is not None for m in mouths.values()):
            return mouths
        return {n: image_anchor(self.panels[n].image_size()) for n in names}

    def has_mouth(self) -> bool:
        """Whether the mouth is tracked in the frame shown (in every visible panel)."""
        names = self._visible_panels()
        anchors = self._anchors(names)
        return bool(names) and all(anchors[n] != image_anchor(self.panels[n].image_size()) for n in names)

    def _apply_zoom(self) -> None:
        """Show every visible panel as the zoom mode says."""
        if self._syncing:
            return
        names = self._visible_panels()
        self._syncing = True
        try:
            if self.zoom_mode == "fit" or (self.zoom_mode == "manual" and self._zoom_rel is None):
                for n in names:
                    self.panels[n].vb.autoRange(padding=0)
                return
            anchors = self._anchors(names)
            rel = (0.0, 0.0, MOUTH_SPAN) if self.zoom_mode == "mouth" else self._zoom_rel
            for n in names:
                self.panels[n].show_view(*absolute_view(rel, anchors[n]))
        finally:
            self._syncing = False

    def _panel_zoomed(self, name: str) -> None:
        """A wheel zoom or a drag in one panel: the others follow (in their own anchor units)."""
        if self._syncing:
            return
        names = self._visible_panels()
        if name not in names:
            return
        anchors = self._anchors(names)
        self._zoom_rel = relative_view(self.panels[name].view_rect(), anchors[name])
        self.zoom_mode = "manual"
        self._apply_zoom()
        self.zoom_changed.emit(self.zoom_mode)

    def fit(self) -> None:
        """Whole frames (Shift+Z)."""
        self.zoom_mode, self._zoom_rel = "fit", None
        self._apply_zoom()
        self.zoom_changed.emit(self.zoom_mode)

    def frame_mouth(self) -> bool:
        """Frame the tracked mouth in every panel and follow it from frame to frame (Z); False if untracked."""
        if not self.has_mouth():
            return False
        self.zoom_mode = "mouth"
        self._apply_zoom()
        self.zoom_changed.emit(self.zoom_mode)
        return True

    def zoom_by(self, factor: float) -> None:
        """Zoom every panel by ``factor`` (> 1 closer) around what it shows now (Ctrl+Plus / Ctrl+Minus)."""
        names = self._visible_panels()
        if not names:
            return
        ref = "composite" if "composite" in names else names[0]
        cx, cy, span = self.panels[ref].view_rect()
        self._set_manual(ref, (cx, cy, span / float(factor)))

    def set_pixel_ratio(self, ratio: float) -> None:
        """Show the composite's pixels at ``ratio`` screen pixels each (1:1, 2:1, 4:1), centred on the mouth."""
        names = self._visible_panels()
        if not names:
            return
        ref = "composite" if "composite" in names else names[0]
        panel = self.panels[ref]
        span = max(panel.vb.width(), 1.0) / float(ratio)
        anchor = self._anchors(names)[ref] if self.has_mouth() else panel.view_rect()
        self._set_manual(ref, (anchor[0], anchor[1], span))

    def _set_manual(self, ref: str, view: tuple[float, float, float]) -> None:
        anchors = self._anchors(self._visible_panels())
        self._zoom_rel = relative_view(view, anchors[ref])
        self.zoom_mode = "manual"
        self._apply_zoom()
        self.zoom_changed.emit(self.zoom_mode)

    def keyPressEvent(self, ev) -> None:
        if ev.key() == Qt.Key.Key_F:
            self.flip()
        else:
            super().keyPressEvent(ev)
