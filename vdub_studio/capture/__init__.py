"""Monocular face capture (docs/method.md section 1): model store, canonical mesh, tracking stage.

Public API
----------
- :func:`face_landmarker_path`, :func:`fetch_face_landmarker`: the verified model bundle.
- :func:`canonical_mesh` -> :class:`CanonicalMesh`: topology, UVs and Procrustes basis.
- :func:`track_faces`, :func:`track_clip` -> :class:`~vdub_studio.core.performance.FaceTrack`.
- :func:`find_faces`: the faces of one frame, left to right, for the face picker.
- :class:`TemporalFilter`: the zero-lag smoother used by the stage.
- :mod:`vdub_studio.capture.camera`: the pose (scaled orthographic) and tracker (perspective) cameras.
"""

from vdub_studio.capture.canonical import CanonicalMesh, canonical_mesh
from vdub_studio.capture.models import face_landmarker_path, fetch_face_landmarker
from vdub_studio.capture.procrustes import Similarity, fit_similarity
from vdub_studio.capture.temporal import TemporalFilter
from vdub_studio.capture.track import STAGE_VERSION, find_faces, track_clip, track_faces

__all__ = [
    "STAGE_VERSION", "CanonicalMesh", "Similarity", "find_faces", "TemporalFilter", "canonical_mesh", "face_landmarker_path",
    "fetch_face_landmarker", "fit_similarity", "track_clip", "track_faces",
]
