"""Jaw silhouette: warp the original frame so that chin and neck follow the new jaw.

When the synthesised jaw sits higher or lower than the original, the frame is
warped (before the new face is drawn over it) by a smooth displacement field
that carries the original chin/jaw contour onto the synthesised one and
vanishes away from the face. The field is a radial-basis interpolant with a
compactly supported Wendland C2 kernel, so:

- it is exact at the contour points (each original contour point lands on its
  synthesised position);
- it is exactly zero farther than the kernel radius from the new contour, which
  bounds the pixels the warp may change (its *support*, part of the region the
  composite may change).
"""

from __future__ import annotations

import cv2
import numpy as np

from vdub_studio.render import _fill_jit

__all__ = ["jaw_warp_field", "warp_box", "apply_warp"]

#: Displacements below this (pixels) cannot change a pixel under ``cv2.remap``'s
#: 1/32-pixel interpolation grid; they are left out of the support.
_NEGLIGIBLE_PX = 1.0 / 64.0
#: Make the maps with the compiled kernel of :mod:`vdub_studio.render._fill_jit` when numba is there (the same values).
USE_JIT = True


def _wendland(r: np.ndarray, radius: float) -> np.ndarray:
    q = np.clip(r / radius, 0.0, 1.0)
    return (1.0 - q) ** 4 * (4.0 * q + 1.0)


_LATTICE_MAPS: dict = {}


def _lattice_maps(bw: int, bh: int, step: int):
    """``cv2.remap`` maps from a box's pixels to a lattice of ``step`` (fixed point, as remap makes them), memoised.

    They depend on the box's size and the step alone; remap converts float maps
    to this form itself on every call (the same values: the tests compare).
    """
    key = (int(bw), int(bh), int(step))
    hit = _LATTICE_MAPS.get(key)
    if hit is None:
        qx = np.broadcast_to(np.arange(bw, dtype=np.float32) / step, (bh, bw))
        qy = np.broadcast_to((np.arange(bh, dtype=np.float32) / step)[:, None], (bh, bw))
        hit = cv2.convertMaps(np.ascontiguousarray(qx), np.ascontiguousarray(qy), cv2.CV_16SC2)
        if len(_LATTICE_MAPS) >= 64:
            _LATTICE_MAPS.clear()
        _LATTICE_MAPS[key] = hit
    return hit


def jaw_warp_field(
    original_contour_px: np.ndarray,
    new_contour_px: np.ndarray,
    *,
    width: int,
    height: int,
    falloff_px: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A backward-warp field moving the original jaw contour onto the new one.

    Parameters
    ----------
    original_contour_px : ndarray, shape (k, 2)
        Contour points (x, y) in the original frame, e.g. landmarks
        :data:`~vdub_studio.core.face_geometry.JAW_CONTOUR`.
    new_contour_px : ndarray, shape (k, 2)
        The same points on the synthesised face.
    width, height : int
        Frame size.
    falloff_px : float
        Kernel radius: the displacement decays to exactly zero at this distance
        from the new contour. It is raised to three times the largest
        displacement, so that the warp stays free of fold-overs.

    Returns
    -------
    map_x, map_y : ndarray, shape (height, width), float32
        For ``cv2.remap``: output pixel ``(row, col)`` samples the original
        frame at ``(map_x, map_y)``; the identity outside the support.
    support : ndarray, shape (height, width), bool
        Pixels the warp may change.

    Examples
    --------
    >>> import numpy as np
    >>> mx, my, sup = jaw_warp_field([[20.0, 30.0]], [[20.0, 26.0]], width=40, height=40, falloff_px=10)
    >>> float(my[26, 20]), bool(sup[5, 5])
    (30.0, False)
    """
    o = np.asarray(original_contour_px, dtype=np.float64)
    n = np.asarray(new_contour_px, dtype=np.float64)
    if o.ndim != 2 or o.shape[1] != 2 or o.shape != n.shape or len(o) == 0:
        raise ValueError(f"contours must both have shape (k, 2), got {o.shape} and {n.shape}")
    if not (np.all(np.isfinite(o)) and np.all(np.isfinite(n))):
        raise ValueError("contour points hold NaN or infinite coordinates")
    width, height = int(width), int(height)
    if width <= 0 or height <= 0:
        raise ValueError(f"width and height must be positive, got {width}x{height}")
    if not falloff_px > 0:
        raise ValueError(f"falloff_px must be positive, got {falloff_px}")

    gy, gx = np.mgrid[0:height, 0:width].astype(np.float32)
    support = np.zeros((height, width), dtype=bool)
    field = warp_box(o, n, width=width, height=height, falloff_px=falloff_px)
    if field is not None:
        (x0, y0, x1, y1), mx, my, moved = field
        box = np.s_[y0:y1, x0:x1]
        gx[box] = mx
        gy[box] = my
        support[box] = moved
    return gx, gy, support


def warp_box(
    original_contour_px: np.ndarray,
    new_contour_px: np.ndarray,
    *,
    width: int,
    height: int,
    falloff_px: float,
) -> tuple[tuple[int, int, int, int], np.ndarray, np.ndarray, np.ndarray] | None:
    """The field of :func:`jaw_warp_field` on the bounding box of its support only.

    Returns
    -------
    None when nothing moves, else ``((x0, y0, x1, y1), map_x, map_y, support)``
    with arrays of the box's shape (absolute frame coordinates in the maps).
    """
    o = np.asarray(original_contour_px, dtype=np.float64)
    n = np.asarray(new_contour_px, dtype=np.float64)
    d = o - n  # backward displacement, defined at the new positions
    if float(np.abs(d).max()) < _NEGLIGIBLE_PX:
        return None
    radius = max(float(falloff_px), 3.0 * float(np.linalg.norm(d, axis=1).max()))

    # merge coincident centres (a singular system otherwise)
    _, first = np.unique(np.round(n, 3), axis=0, return_index=True)
    first = np.sort(first)
    c, dc = n[first], d[first]
    phi = _wendland(np.linalg.norm(c[:, None] - c[None], axis=2), radius)
    wts = np.linalg.solve(phi + 1e-9 * np.eye(len(c)), dc)

    x0 = max(int(np.floor(c[:, 0].min() - radius)), 0)
    x1 = min(int(np.ceil(c[:, 0].max() + radius)) + 1, int(width))
    y0 = max(int(np.floor(c[:, 1].min() - radius)), 0)
    y1 = min(int(np.ceil(c[:, 1].max() + radius)) + 1, int(height))
    if x1 <= x0 or y1 <= y0:
        return None
    # The field is smooth at the scale of the radius: evaluate it on a lattice of
    # an eighth of the radius and interpolate bilinearly (exact on the lattice; elsewhere
    # within about |d| / 35: 0.2 px for a 7 px jaw move, measured against step 1).
    step = max(1, min(16, int(radius // 8)))
    lx = x0 + step * np.arange((x1 - 1 - x0) // step + 2, dtype=np.float64)
    ly = y0 + step * np.arange((y1 - 1 - y0) // step + 2, dtype=np.float64)
    cx_, cy_ = np.meshgrid(lx, ly)
    # kernel of every centre at every lattice point, summed over the centres in order
    k = _wendland(np.hypot(cx_[None] - c[:, 0, None, None], cy_[None] - c[:, 1, None, None]), radius)
    coarse = np.stack([(wts[:, 0, None, None] * k).sum(axis=0), (wts[:, 1, None, None] * k).sum(axis=0)], axis=-1)
    bw, bh = x1 - x0, y1 - y0
    m1, m2 = _lattice_maps(bw, bh, step)
    fine = cv2.remap(coarse.astype(np.float32), m1, m2, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    if _fill_jit.HAVE_NUMBA and USE_JIT:
        map_x, map_y, moved = _fill_jit.jaw_maps(fine, x0, y0, _NEGLIGIBLE_PX)
        return (x0, y0, x1, y1), map_x, map_y, moved
    disp_x, disp_y = fine[..., 0], fine[..., 1]
    moved = (disp_x * disp_x + disp_y * disp_y) >= _NEGLIGIBLE_PX ** 2
    px = np.arange(x0, x1, dtype=np.float32)[None, :]
    py = np.arange(y0, y1, dtype=np.float32)[:, None]
    map_x = np.where(moved, px + disp_x, px).astype(np.float32)
    map_y = np.where(moved, py + disp_y, py).astype(np.float32)
    return (x0, y0, x1, y1), map_x, map_y, moved


def apply_warp(frame: np.ndarray, map_x: np.ndarray, map_y: np.ndarray, support: np.ndarray) -> np.ndarray:
    """Warp ``frame`` with a field from :func:`jaw_warp_field`, changing only ``support``.

    Parameters
    ----------
    frame : ndarray, shape (h, w, c) or (h, w)
    map_x, map_y : ndarray, shape (h, w), float32
    support : ndarray, shape (h, w), bool

    Returns
    -------
    ndarray
        A new frame, bit-identical to ``frame`` outside ``support``.
    """
    f = np.asarray(frame)
    h, w = f.shape[:2]
    for name, a in (("map_x", map_x), ("map_y", map_y), ("support", support)):
        if np.shape(a) != (h, w):
            raise ValueError(f"{name} has shape {np.shape(a)}, the frame is {(h, w)}")
    out = f.copy()
    rows = np.flatnonzero(np.any(support, axis=1))
    if not rows.size:
        return out
    cols = np.flatnonzero(np.any(support[rows[0]:rows[-1] + 1], axis=0))
    box = np.s_[rows[0]:rows[-1] + 1, cols[0]:cols[-1] + 1]
    patch = cv2.remap(f, np.ascontiguousarray(map_x[box], dtype=np.float32),
                      np.ascontiguousarray(map_y[box], dtype=np.float32),
                      cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    sup = support[box]
    out[box][sup] = patch[sup]
    return out
