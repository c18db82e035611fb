"""The two camera models of a :class:`~vdub_studio.core.performance.FaceTrack`.

- The *pose* (``rotation``, ``scale``, ``translation``) is a scaled-orthographic
  camera in pixel units, fitted by the capture stage:
  ``pixels ~= scale * canonical @ rotation.T + translation`` (see
  :func:`project_pose`).
- The tracker's ``transforms`` are MediaPipe's facial transformation matrices:
  they place the canonical face (cm) in a virtual *perspective* camera that
  looks down -z with y up, a vertical field of view of
  :data:`TRACKER_VERTICAL_FOV_DEG` and the principal point at the frame centre
  (see :func:`project_tracker`).
"""

from __future__ import annotations

import numpy as np

#: Vertical field of view of MediaPipe's virtual camera (degrees).
TRACKER_VERTICAL_FOV_DEG = 63.0
#: Its near and far planes in cm.
TRACKER_NEAR_CM = 1.0
TRACKER_FAR_CM = 10000.0


def project_pose(points: np.ndarray, rotation: np.ndarray, scale: np.ndarray, translation: np.ndarray) -> np.ndarray:
    """Pixels of canonical ``points`` under per-frame poses.

    Parameters
    ----------
    points : ndarray, shape (n, 3) or (f, n, 3)
        Canonical-frame points (cm).
    rotation : ndarray, shape (f, 3, 3)
    scale : ndarray, shape (f,)
    translation : ndarray, shape (f, 3)

    Returns
    -------
    ndarray, shape (f, n, 3)
        x, y in pixels and depth in pixel units (larger is farther).
    """
    pts = np.broadcast_to(np.asarray(points, np.float64), (len(scale),) + np.shape(points)[-2:])
    return np.asarray(scale)[:, None, None] * np.einsum("fni,fji->fnj", pts, rotation) \
        + np.asarray(translation)[:, None, :]


def project_tracker(points: np.ndarray, transforms: np.ndarray, width: int, height: int) -> np.ndarray:
    """Pixels of canonical ``points`` through the tracker's matrices and perspective camera.

    Parameters
    ----------
    points : ndarray, shape (n, 3)
        Canonical-frame points (cm).
    transforms : ndarray, shape (f, 4, 4)
        ``FaceTrack.transforms``.
    width, height : int
        Frame size in pixels.

    Returns
    -------
    ndarray, shape (f, n, 2)
        Pixel coordinates (x right, y down).
    """
    pts = np.concatenate([np.asarray(points, np.float64), np.ones((len(points), 1))], axis=1)
    cam = np.einsum("fij,nj->fni", np.asarray(transforms, np.float64), pts)[..., :3]
    focal = 1.0 / np.tan(np.radians(TRACKER_VERTICAL_FOV_DEG) / 2)
    depth = -cam[..., 2]
    x_ndc = focal * cam[..., 0] / depth * (height / width)
    y_ndc = focal * cam[..., 1] / depth
    return np.stack([(x_ndc + 1) / 2 * width, (1 - y_ndc) / 2 * height], axis=-1)
