"""Synthetic face helpers of the capture tests."""

from __future__ import annotations

import numpy as np

from vdub_studio.capture.canonical import CanonicalMesh


def rotation(yaw: float, pitch: float, roll: float) -> np.ndarray:
    """A proper rotation from three angles in radians."""
    cy, sy, cp, sp, cr, sr = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch), np.cos(roll), np.sin(roll)
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rx = np.array([[1, 0, 0], [0, cp, -sp], [0, sp, cp]])
    rz = np.array([[cr, -sr, 0], [sr, cr, 0], [0, 0, 1]])
    return rz @ rx @ ry


#: Canonical (y up, z to the viewer) to pixel (y down, z away) axes.
FLIP = np.diag([1.0, -1.0, -1.0])


def make_mesh() -> CanonicalMesh:
    """A face-sized random 'canonical mesh' of 468 vertices with 33 rigid points."""
    rng = np.random.default_rng(7)
    verts = (rng.normal(size=(468, 3)) * [5.0, 6.0, 3.0]).astype(np.float32)
    ids = np.sort(rng.choice(468, 33, replace=False)).astype(np.int32)
    weights = rng.uniform(0.005, 0.12, 33).astype(np.float32)
    return CanonicalMesh(
        vertices=verts, uv=rng.uniform(0, 1, (468, 2)).astype(np.float32),
        triangles=rng.integers(0, 468, (898, 3)).astype(np.int32),
        procrustes_ids=ids, procrustes_weights=weights,
    )


def pose_face(mesh: CanonicalMesh, rot: np.ndarray, scale: float, trans) -> np.ndarray:
    """478 pixel landmarks of the mesh under a pose (iris points copy eye vertices)."""
    pts = scale * mesh.vertices.astype(np.float64) @ (rot @ FLIP).T + np.asarray(trans, float)
    return np.concatenate([pts, pts[:10]]).astype(np.float32)
