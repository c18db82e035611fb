"""Monocular face capture (DESIGN.md 1.1): model store, canonical mesh, tracking stage.

Public API
----------
- :func:`face_landmarker_path`, :func:`fetch_face_landmarker`: the verified model bundle.
- :func:`canonical_mesh` -> :class:`CanonicalMesh`: topology, UVs and Procrustes basis.
- :func:`track_faces`, :func:`track_clip` -> :class:`~vdub_studio.core.performance.FaceTrack`.
- :class:`TemporalFilter`: the zero-lag smoother used by the stage.
- :mod:`vdub_studio.capture.camera`: the pose (scaled orthographic) and tracker (perspective) cameras.
"""

from vdub_studio.capture.canonical import CanonicalMesh, canonical_mesh
from vdub_studio.capture.models import face_landmarker_path, fetch_face_landmarker
from vdub_studio.capture.procrustes import Similarity, fit_similarity
from vdub_studio.capture.temporal import TemporalFilter
from vdub_studio.capture.track import track_clip, track_faces

__all__ = [
    "CanonicalMesh", "Similarity", "TemporalFilter", "canonical_mesh", "face_landmarker_path",
    "fetch_face_landmarker", "fit_similarity", "track_clip", "track_faces",
]
