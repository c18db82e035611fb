"""What both 3D views draw (the pyqtgraph wireframes and the pyvista view): kept apart from
either view so that neither imports the other."""

from __future__ import annotations

import numpy as np

from vdub_studio.capture.canonical import canonical_mesh
from vdub_studio.pipeline.editing import EditingSession


def canonical_triangles() -> np.ndarray | None:
    """The canonical face mesh's triangles (None when the model bundle is missing)."""
    try:
        return canonical_mesh().triangles
    except Exception:  # no model bundle yet: the view says so instead of failing
        return None


def frame_meshes(session: EditingSession, geometry: np.ndarray | None, frame: int) -> dict[str, np.ndarray | None]:
    """Captured and synthesised vertices (468, 3) of ``frame`` (None when unavailable)."""
    tr = session.target_track
    captured = None
    if tr is not None and frame < tr.n_frames and tr.valid[frame]:
        captured = np.asarray(tr.canonical[frame], dtype=np.float64)
    synthesised = None
    if geometry is not None and frame < len(geometry):
        synthesised = np.asarray(geometry[frame], dtype=np.float64)
    return {"captured": captured, "synthesised": synthesised}
