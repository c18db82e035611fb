"""The 3D view: the captured and synthesised face meshes of the current frame, side by side.

:func:`make_mesh_view` returns the shaded pyvista view
(:class:`~vdub_studio.gui.mesh_view_vtk.VtkMeshView`) when Qt can create an
OpenGL context, else :class:`MeshView`: wireframes drawn with pyqtgraph (an
orthographic projection turned by the yaw slider) that need no GL at all
(the offscreen platform of the tests, a remote session without GLX). Both
answer the editor's question "is the synthesised mouth shaped like the
capture?". Meshes are in the canonical face frame (cm, y up).
"""

from __future__ import annotations

import numpy as np
import pyqtgraph as pg
from PySide6.QtCore import Qt
from PySide6.QtWidgets import QHBoxLayout, QLabel, QSlider, QVBoxLayout, QWidget

from vdub_studio.gui.mesh_data import canonical_triangles, frame_meshes


def mesh_edges(triangles: np.ndarray) -> np.ndarray:
    """Unique undirected edges (m, 2) of a triangle list (t, 3)."""
    e = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    e.sort(axis=1)
    return np.unique(e, axis=0)


def project(vertices: np.ndarray, yaw_deg: float) -> np.ndarray:
    """Orthographic view of (n, 3) vertices turned by ``yaw_deg`` about the vertical axis -> (n, 2)."""
    a = np.radians(yaw_deg)
    c, s = np.cos(a), np.sin(a)
    x = c * vertices[:, 0] + s * vertices[:, 2]
    return np.stack([x, vertices[:, 1]], axis=1)


def _pairs(points: np.ndarray, edges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    seg = points[edges.ravel()]
    return seg[:, 0], seg[:, 1]


def gl_available() -> bool:
    """Whether the running Qt platform can create an OpenGL context (the pyvista view needs one)."""
    import os

    from PySide6.QtGui import QGuiApplication, QOffscreenSurface, QOpenGLContext

    if os.environ.get("VDUB_NO_VTK") or QGuiApplication.platformName() in ("offscreen", "minimal", "vnc"):
        return False
    ctx, surface = QOpenGLContext(), QOffscreenSurface()
    surface.create()
    try:
        return bool(ctx.create() and surface.isValid() and ctx.makeCurrent(surface))
    finally:
        ctx.doneCurrent()
        surface.destroy()


def make_mesh_view(session, model, *, prefer_vtk: bool = True, parent: QWidget | None = None) -> QWidget:
    """The pyvista 3D view when a GL context can be made, else the pyqtgraph wireframes.

    The chosen kind is the widget's ``backend`` attribute ("vtk" or "pyqtgraph").
    """
    if prefer_vtk and gl_available():
        try:   # pyvista and pyvistaqt take 5-17 s to import on a loaded machine (2026-12-18): only when GL works
            from vdub_studio.gui.mesh_view_vtk import VtkMeshView

            return VtkMeshView(session, model, parent=parent)
        except Exception as exc:  # VTK could not start here: the wireframes still answer the question
            view = MeshView(session, model, parent=parent)
            view.status.setText(f"3D wireframe (VTK failed: {exc})")
            return view
    return MeshView(session, model, parent=parent)


class MeshView(QWidget):
    """Captured (target) and synthesised meshes at the playhead, as pyqtgraph wireframes."""

    backend = "pyqtgraph"

    def __init__(self, session, model, *, triangles: np.ndarray | None = None, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.session, self.model = session, model
        self.geometry: np.ndarray | None = None   #: synthesised meshes per frame, from the pipeline
        if triangles is None:
            triangles = canonical_triangles()
        self.edges = mesh_edges(np.asarray(triangles)) if triangles is not None else None
        self.graphics = pg.GraphicsLayoutWidget()
        self.graphics.setBackground((25, 25, 28))
        self.plots = {}
        self.wires = {}
        for col, name in enumerate(("captured", "synthesised")):
            p = self.graphics.addPlot(row=0, col=col, title=name)
            p.setAspectLocked(True)
            p.hideAxis("left")
            p.hideAxis("bottom")
            self.wires[name] = p.plot([], [], pen=pg.mkPen((120, 200, 255) if col == 0 else (255, 200, 90), width=1),
                                      connect="pairs")
            self.plots[name] = p
        self.yaw = QSlider(Qt.Orientation.Horizontal, minimum=-90, maximum=90, value=0)
        self.yaw.setToolTip("Turn both meshes about the vertical axis (degrees)")
        self.status = QLabel("")
        row = QHBoxLayout()
        row.addWidget(QLabel("yaw"))
        row.addWidget(self.yaw, 1)
        row.addWidget(self.status)
        lay = QVBoxLayout(self)
        lay.addWidget(self.graphics, 1)
        lay.addLayout(row)
        self.yaw.valueChanged.connect(lambda _v: self.refresh())
        self._drawn: tuple | None = None      #: (frame, yaw, geometry id) last drawn
        model.playhead_moved.connect(lambda _t: self.refresh(only_if_changed=True))
        self.refresh()

    def showEvent(self, ev) -> None:
        super().showEvent(ev)
        self.refresh(only_if_changed=True)   # it skipped frames while hidden

    def meshes(self, frame: int) -> dict[str, np.ndarray | None]:
        """Captured and synthesised vertices (468, 3) of ``frame`` (None when unavailable)."""
        return frame_meshes(self.session, self.geometry, frame)

    def close_view(self) -> None:
        """Nothing to release (the VTK view frees its render window here)."""

    def set_geometry(self, geometry: np.ndarray | None) -> None:
        """Synthesised meshes (f, 468, 3) computed off the GUI thread."""
        self.geometry = geometry
        self.refresh()

    def refresh(self, *, only_if_changed: bool = False) -> None:
        """Draw the meshes of the playhead's frame.

        ``only_if_changed`` (the playhead's per-tick calls) skips a hidden view
        (a tab behind another) and a frame already drawn: during playback the
        playhead moves several times per frame.
        """
        if self.edges is None:
            self.status.setText("no face mesh (model bundle missing)")
            return
        key = (self.model.frame, self.yaw.value(), id(self.geometry))
        if only_if_changed and (not self.isVisible() or key == self._drawn):
            return
        self._drawn = key
        meshes = self.meshes(self.model.frame)
        missing = []
        for name, verts in meshes.items():
            if verts is None:
                self.wires[name].setData([], [])
                missing.append(name)
                continue
            x, y = _pairs(project(verts, self.yaw.value()), self.edges)
            self.wires[name].setData(x, y)
        self.status.setText(("not available: " + ", ".join(missing)) if missing else "")
