"""The shaded 3D view in pyvista: captured and synthesised meshes of the playhead's frame.

Two linked viewports of one :class:`pyvistaqt.QtInteractor` (drag to turn
both, wheel to zoom), the captured mesh (target track, canonical frame) on the
left and the synthesised one (``MotionResult.synthesised_geometry()``) on the
right, both on the canonical mesh's triangles. Only the vertex positions change
with the playhead; the view renders only while it is visible.
"""

from __future__ import annotations

import numpy as np
import pyvista as pv
from pyvistaqt import QtInteractor
from PySide6.QtWidgets import QHBoxLayout, QLabel, QPushButton, QVBoxLayout, QWidget

from vdub_studio.gui.mesh_data import canonical_triangles, frame_meshes

COLOURS = {"captured": (0.47, 0.78, 1.0), "synthesised": (1.0, 0.78, 0.35)}


class VtkMeshView(QWidget):
    """Captured (target) and synthesised meshes at the playhead, shaded by VTK."""

    backend = "vtk"

    def __init__(self, session, model, *, triangles: np.ndarray | None = None, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.session, self.model = session, model
        self.geometry: np.ndarray | None = None
        tris = np.asarray(triangles if triangles is not None else canonical_triangles())
        self.plotter = QtInteractor(self, shape=(1, 2), border=False, auto_update=False)
        self.plotter.set_background((0.1, 0.1, 0.11))
        self.meshes_pd: dict[str, pv.PolyData] = {}
        self.actors = {}
        n = int(tris.max()) + 1
        faces = np.hstack([np.full((len(tris), 1), 3, np.int64), tris.astype(np.int64)]).ravel()
        for col, name in enumerate(("captured", "synthesised")):
            self.plotter.subplot(0, col)
            # the mesh's own point normals (recomputed per frame) give the smooth shading: with
            # smooth_shading pyvista would draw a copy that does not follow the playhead
            pd = pv.PolyData(np.random.default_rng(col).random((n, 3)).astype(np.float32), faces)
            pd.compute_normals(inplace=True, cell_normals=False)
            self.meshes_pd[name] = pd
            self.actors[name] = self.plotter.add_mesh(pd, color=COLOURS[name], show_edges=True,
                                                      edge_color=(0.25, 0.25, 0.28), line_width=0.3,
                                                      specular=0.2)
            self.actors[name].prop.interpolation = "gouraud"
            self.plotter.add_text(name, font_size=9, color="white")
        self.plotter.link_views()
        self._framed = False
        self.status = QLabel("")
        front = QPushButton("Front")
        front.setToolTip("Look at both meshes from the front again")
        front.clicked.connect(self.reset_view)
        row = QHBoxLayout()
        row.addWidget(self.status, 1)
        row.addWidget(front)
        lay = QVBoxLayout(self)
        lay.setContentsMargins(0, 0, 0, 0)
        lay.addWidget(self.plotter.interactor, 1)
        lay.addLayout(row)
        model.playhead_moved.connect(lambda _t: self.refresh())
        self.refresh()

    def meshes(self, frame: int) -> dict[str, np.ndarray | None]:
        """Captured and synthesised vertices (468, 3) of ``frame`` (None when unavailable)."""
        return frame_meshes(self.session, self.geometry, frame)

    def set_geometry(self, geometry: np.ndarray | None) -> None:
        """Synthesised meshes (f, 468, 3) computed off the GUI thread."""
        self.geometry = geometry
        self.refresh()

    def reset_view(self) -> None:
        """Frontal view (the canonical face looks along +z, y up) fitted to the meshes."""
        self.plotter.subplot(0, 0)
        self.plotter.view_xy()
        self.plotter.reset_camera()
        self.plotter.camera.zoom(0.85)   # a margin around the face
        self.plotter.render()

    def refresh(self) -> None:
        meshes = self.meshes(self.model.frame)
        missing = []
        for name, verts in meshes.items():
            ok = verts is not None and len(verts) >= self.meshes_pd[name].n_points
            self.actors[name].SetVisibility(bool(ok))
            if not ok:
                missing.append(name)
                continue
            self.meshes_pd[name].points = np.asarray(verts[: self.meshes_pd[name].n_points], np.float32)
            self.meshes_pd[name].compute_normals(inplace=True, cell_normals=False)
        self.status.setText(("not available: " + ", ".join(missing)) if missing else "")
        if len(missing) < 2 and not self._framed:
            self._framed = True
            self.reset_view()
        elif self.isVisible():
            self.plotter.render()

    def close_view(self) -> None:
        """Release the render window (before the widget goes)."""
        self.plotter.close()
