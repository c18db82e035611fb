"""Polygon geometry for the mouth interior: masks, piecewise-affine warps, billboard warps.

The building blocks of :mod:`vdub_studio.render.interior`:

- :func:`polygon_area` and :func:`polygon_mask`: the inner-lip opening as a region;
- :func:`fan_triangles` and :func:`warp_polygon`: a piecewise-affine warp of an
  image from one polygon onto another (a fan of triangles around the vertex
  centroid, rasterised with :func:`~vdub_studio.render.raster.rasterise` so that
  each pixel of the target polygon gets its source position, then one
  ``cv2.remap``);
- :func:`warp_quad`: a textured quad (a billboard) warped by the homography of
  its four corners (``cv2.warpPerspective``), clipped to a mask.

All functions work in pixel coordinates with pixel centres at integer
positions (the convention of ``cv2.remap`` and of the rasteriser) and write
nothing outside the region they return.
"""

from __future__ import annotations

import cv2
import numpy as np

from vdub_studio.render import _fill_jit
from vdub_studio.render.composite import masked_copy
from vdub_studio.render.raster import rasterise

__all__ = [
    "polygon_area",
    "polygon_mask",
    "fill_polygon",
    "fan_triangles",
    "polygon_box",
    "warp_polygon",
    "warp_quad",
    "ring_mask",
    "LUMA",
    "luma",
]

#: Polygons with less area than this (px^2) are treated as closed.
MIN_AREA_PX = 1.0
#: ITU-R BT.601 luma weights.
LUMA = np.array([0.299, 0.587, 0.114], dtype=np.float32)


def luma(rgb: np.ndarray) -> np.ndarray:
    """Luma of RGB pixels (``(..., 3)`` -> ``(...)``, float32, in the input's units)."""
    return np.asarray(rgb, np.float32) @ LUMA


def _poly(points: np.ndarray, name: str) -> np.ndarray:
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] < 2 or len(p) < 3:
        raise ValueError(f"{name} must have shape (n >= 3, 2), got {np.shape(points)}")
    p = p[:, :2]
    if not np.all(np.isfinite(p)):
        raise ValueError(f"{name} holds NaN or infinite coordinates")
    return p


def polygon_area(polygon: np.ndarray) -> float:
    """Unsigned area of a simple polygon (shoelace formula).

    Parameters
    ----------
    polygon : ndarray, shape (n, 2)

    Returns
    -------
    float

    Examples
    --------
    >>> polygon_area(np.array([[0, 0], [4, 0], [4, 3], [0, 3]]))
    12.0
    """
    p = _poly(polygon, "polygon")
    x, y = p[:, 0], p[:, 1]
    xn, yn = np.concatenate([x[1:], x[:1]]), np.concatenate([y[1:], y[:1]])  # np.roll(., -1), cheaper
    return float(abs(np.dot(x, yn) - np.dot(y, xn)) / 2.0)


def polygon_box(polygon: np.ndarray, width: int, height: int, margin: int = 1) -> tuple[int, int, int, int] | None:
    """Half-open pixel box ``(x0, y0, x1, y1)`` around a polygon, clipped to the frame (None when empty)."""
    p = _poly(polygon, "polygon")
    x0 = max(int(np.floor(p[:, 0].min())) - margin, 0)
    y0 = max(int(np.floor(p[:, 1].min())) - margin, 0)
    x1 = min(int(np.ceil(p[:, 0].max())) + 1 + margin, int(width))
    y1 = min(int(np.ceil(p[:, 1].max())) + 1 + margin, int(height))
    if x1 <= x0 or y1 <= y0:
        return None
    return x0, y0, x1, y1


def fan_triangles(n: int) -> np.ndarray:
    """Triangles of an ``n``-gon fanned around an extra centre vertex (index ``n``).

    Returns
    -------
    ndarray, shape (n, 3), int32
        ``(n, i, i + 1 mod n)`` for every edge.
    """
    if int(n) < 3:
        raise ValueError(f"a polygon needs at least 3 vertices, got {n}")
    i = np.arange(int(n))
    return np.column_stack([np.full(int(n), int(n)), i, (i + 1) % int(n)]).astype(np.int32)


def polygon_mask(polygon: np.ndarray, shape: tuple[int, int], *, dilate_px: int = 0) -> np.ndarray:
    """Pixels whose centre lies inside a polygon.

    Parameters
    ----------
    polygon : ndarray, shape (n, 2)
        Vertices in pixels, in loop order.
    shape : (int, int)
        ``(height, width)`` of the mask.
    dilate_px : int, default 0
        Grow the region by this many pixels.

    Returns
    -------
    ndarray, shape (h, w), bool
        Empty when the polygon has (almost) no area.

    Examples
    --------
    >>> m = polygon_mask(np.array([[1, 1], [6, 1], [6, 4], [1, 4]]), (8, 8))
    >>> int(m.sum()), bool(m[2, 3]), bool(m[6, 6])
    (24, True, False)
    """
    p = _poly(polygon, "polygon")
    h, w = int(shape[0]), int(shape[1])
    out = np.zeros((h, w), dtype=bool)
    box = polygon_box(p, w, h, margin=1 + int(dilate_px))
    if polygon_area(p) < MIN_AREA_PX or box is None:
        return out
    x0, y0, x1, y1 = box
    centre = p.mean(axis=0)
    if _is_star(p, centre, strict=True):
        # the fan of a star-shaped loop covers exactly its closed inside: fill that by scanlines
        m = fill_polygon(p - [x0, y0], x1 - x0, y1 - y0)
    else:
        v = np.concatenate([p, centre[None]]) - np.array([x0, y0])
        m = rasterise(v, fan_triangles(len(p)), width=x1 - x0, height=y1 - y0).mask
        if not _is_star(p, centre):
            # a fan over a non-star-shaped loop spills outside it: keep the even-odd inside
            fill = np.zeros(m.shape, np.uint8)
            cv2.fillPoly(fill, [np.round((p - [x0, y0]) * 16).astype(np.int32)], 1, lineType=cv2.LINE_8, shift=4)
            m = m & (fill > 0)
    if dilate_px > 0:
        k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * int(dilate_px) + 1,) * 2)
        m = cv2.dilate(m.astype(np.uint8), k) > 0
    out[y0:y1, x0:x1] = m
    return out


#: Pixel centres this close (px) to an edge count as on it (inside), like the rasteriser's edge test.
_EDGE_EPS = 1e-9
#: Fill with the compiled kernel of :mod:`vdub_studio.render._fill_jit` when numba is there (the same pixels).
USE_JIT = True


def fill_polygon(p: np.ndarray, w: int, h: int) -> np.ndarray:
    """Pixel centres inside or on a simple polygon (even-odd spans per row, plus the boundary itself).

    ``p`` is an (n, 2) array of vertices in pixels; returns an (h, w) bool mask.
    The same pixels as rasterising the polygon's fan around its centroid when
    the polygon is star-shaped (an edge-on pixel centre belongs to a fan
    triangle too), at the cost of a few array operations per row instead of a
    general triangle rasteriser.
    """
    if _fill_jit.HAVE_NUMBA and USE_JIT:
        return _fill_jit.fill_polygon(p, w, h)
    ax, ay = p[:, 0], p[:, 1]
    bx, by = np.concatenate([ax[1:], ax[:1]]), np.concatenate([ay[1:], ay[:1]])
    y = np.arange(h, dtype=np.float64)[:, None]
    flat = ay == by
    dy = np.where(flat, 1.0, by - ay)
    xc = ax + (y - ay) / dy * (bx - ax)  # (h, n): where each edge's line meets the row
    # interior spans: half-open crossings (each vertex counted once), paired in x order
    cross = ~flat & (((ay <= y) & (y < by)) | ((by <= y) & (y < ay)))
    xs = np.sort(np.where(cross, xc, np.inf), axis=1)
    k = cross.sum(axis=1)
    lo_parts, hi_parts, row_parts = [], [], []
    for j in range(0, int(k.max(initial=0)), 2):
        rows = np.flatnonzero(k > j + 1)
        lo_parts.append(xs[rows, j])
        hi_parts.append(xs[rows, j + 1])
        row_parts.append(rows)
    # the boundary: every edge's points on the row (a horizontal edge's whole length)
    touch = (np.minimum(ay, by) <= y) & (y <= np.maximum(ay, by))
    rows, edges = np.nonzero(touch)
    xe = xc[rows, edges]
    f = flat[edges]
    lo_parts.append(np.where(f, np.minimum(ax, bx)[edges], xe))
    hi_parts.append(np.where(f, np.maximum(ax, bx)[edges], xe))
    row_parts.append(rows)
    lo, hi, rows = np.concatenate(lo_parts), np.concatenate(hi_parts), np.concatenate(row_parts)
    c0 = np.clip(np.ceil(lo - _EDGE_EPS), 0, w).astype(np.int64)
    c1 = np.clip(np.floor(hi + _EDGE_EPS) + 1, 0, w).astype(np.int64)
    keep = c1 > c0
    base = rows[keep] * (w + 1)
    size = h * (w + 1)
    diff = np.bincount(base + c0[keep], minlength=size) - np.bincount(base + c1[keep], minlength=size)
    return np.cumsum(diff.reshape(h, w + 1)[:, :w], axis=1) > 0


def _is_star(p: np.ndarray, centre: np.ndarray, *, strict: bool = False) -> bool:
    """Every fan triangle has the same orientation (the centre sees all edges).

    With ``strict``, also none is degenerate (an edge in line with the centre:
    the rasteriser skips such a triangle, so its edge is not covered for itself).
    """
    a = p - centre
    b = np.concatenate([a[1:], a[:1]])
    cross = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    big = np.abs(cross) > 1e-9
    if strict and not big.all():
        return False
    return bool(np.all(cross[big] > 0) or np.all(cross[big] < 0))


def warp_polygon(
    source: np.ndarray,
    source_polygon: np.ndarray,
    target_polygon: np.ndarray,
    *,
    shape: tuple[int, int],
    dilate_px: int = 0,
) -> tuple[np.ndarray, np.ndarray]:
    """Piecewise-affine warp of the inside of one polygon onto another.

    Both polygons are fanned around their vertex centroids into matching
    triangles; every triangle of the target takes the affine image of its
    source triangle. Vertex ``k`` of the source lands on vertex ``k`` of the
    target.

    Parameters
    ----------
    source : ndarray, shape (hs, ws) or (hs, ws, c)
        The source image (any dtype ``cv2.remap`` takes).
    source_polygon, target_polygon : ndarray, shape (n, 2)
        Corresponding loops in pixels of the source and of the target image.
    shape : (int, int)
        ``(height, width)`` of the target image.
    dilate_px : int, default 0
        Also fill this many pixels around the target polygon (extrapolating
        the edge triangles' maps), so that no seam is left under the lip edge.

    Returns
    -------
    warped : ndarray, shape (h, w[, c]), float32
        The warped image inside ``mask``, 0 elsewhere.
    mask : ndarray, shape (h, w), bool
        The pixels written (empty when the target polygon has no area).
    """
    src = np.asarray(source)
    if src.ndim not in (2, 3) or src.size == 0:
        raise ValueError(f"source must be an (h, w) or (h, w, c) image, got shape {src.shape}")
    sp = _poly(source_polygon, "source_polygon")
    tp = _poly(target_polygon, "target_polygon")
    if sp.shape != tp.shape:
        raise ValueError(f"source_polygon {sp.shape} and target_polygon {tp.shape} must match")
    h, w = int(shape[0]), int(shape[1])
    out = np.zeros((h, w) + src.shape[2:], dtype=np.float32)
    mask = polygon_mask(tp, (h, w), dilate_px=dilate_px)
    box = polygon_box(tp, w, h, margin=2 + int(dilate_px))
    if not mask.any() or box is None:
        return out, mask
    x0, y0, x1, y1 = box
    sub = mask[y0:y1, x0:x1]
    n = len(tp)
    tv = np.concatenate([tp, tp.mean(axis=0)[None]]) - np.array([x0, y0])
    sv = np.concatenate([sp, sp.mean(axis=0)[None]])
    tris = fan_triangles(n)
    r = rasterise(tv, tris, width=x1 - x0, height=y1 - y0, attributes=sv)
    mx = np.ascontiguousarray(r.attributes[..., 0])
    my = np.ascontiguousarray(r.attributes[..., 1])
    missing = sub & ~r.mask
    if missing.any():
        # dilated rim (and even-odd corners): extend the nearest triangle's affine map
        _extrapolate(mx, my, missing, tv, sv, tris)
    warped = cv2.remap(src if src.dtype != np.bool_ else src.astype(np.uint8), mx, my, cv2.INTER_LINEAR,
                       borderMode=cv2.BORDER_REPLICATE).astype(np.float32)
    region = out[y0:y1, x0:x1]
    if warped.ndim == 3 and warped.shape[2] == 3:
        masked_copy(region, warped, sub)
    else:
        region[sub] = warped[sub]
    return out, mask


def _extrapolate(mx, my, missing, tv, sv, tris):
    """Source positions of ``missing`` pixels from the affine map of the nearest fan triangle.

    Neighbouring triangles' maps agree on their shared edge, so which one is
    taken barely matters a pixel or two outside the polygon.
    """
    ys, xs = np.nonzero(missing)
    cent = tv[tris].mean(axis=1)[:, :2]
    tri = np.argmin((cent[None, :, 0] - xs[:, None]) ** 2 + (cent[None, :, 1] - ys[:, None]) ** 2, axis=1)
    maps = np.zeros((len(tris), 2, 3))
    for k in np.unique(tri):
        if abs(_area2(tv[tris[k], :2])) <= 1e-9:
            # a degenerate triangle: its source centroid
            maps[k, :, 2] = sv[tris[k], :2].mean(axis=0)
        else:
            maps[k] = cv2.getAffineTransform(tv[tris[k], :2].astype(np.float32), sv[tris[k], :2].astype(np.float32))
    a = maps[tri]
    x, y = xs.astype(np.float64), ys.astype(np.float64)
    mx[ys, xs] = a[:, 0, 0] * x + a[:, 0, 1] * y + a[:, 0, 2]
    my[ys, xs] = a[:, 1, 0] * x + a[:, 1, 1] * y + a[:, 1, 2]


def _area2(t: np.ndarray) -> float:
    return float((t[1, 0] - t[0, 0]) * (t[2, 1] - t[0, 1]) - (t[2, 0] - t[0, 0]) * (t[1, 1] - t[0, 1]))


def warp_quad(
    texture: np.ndarray,
    source_quad: np.ndarray,
    target_quad: np.ndarray,
    *,
    clip: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Draw a textured quad (a billboard) into a frame-sized buffer, clipped to a mask.

    Parameters
    ----------
    texture : ndarray, shape (ht, wt, c), float32
        The billboard's texture; the quad ``source_quad`` of it is drawn.
    source_quad, target_quad : ndarray, shape (4, 2)
        Corners in texture pixels and in frame pixels, in the same order.
    clip : ndarray, shape (h, w), bool
        Only pixels inside ``clip`` (and inside the target quad) are written.

    Returns
    -------
    drawn : ndarray, shape (h, w, c), float32
        The texture inside ``mask``, 0 elsewhere.
    mask : ndarray, shape (h, w), bool
        ``clip`` and the target quad; empty when the quad is degenerate.
    """
    tex = np.asarray(texture, dtype=np.float32)
    if tex.ndim == 2:
        tex = tex[..., None]
    sq = np.asarray(source_quad, dtype=np.float64)[:, :2]
    tq = np.asarray(target_quad, dtype=np.float64)[:, :2]
    if sq.shape != (4, 2) or tq.shape != (4, 2):
        raise ValueError(f"quads must have shape (4, 2), got {sq.shape} and {tq.shape}")
    cm = np.asarray(clip, dtype=bool)
    h, w = cm.shape
    out = np.zeros((h, w, tex.shape[2]), dtype=np.float32)
    if polygon_area(tq) < MIN_AREA_PX or polygon_area(sq) < MIN_AREA_PX or not np.all(np.isfinite(tq)):
        return out, np.zeros((h, w), bool)
    qm = polygon_mask(tq, (h, w)) & cm
    box = polygon_box(tq, w, h)
    if box is None or not qm.any():
        return out, np.zeros((h, w), bool)
    x0, y0, x1, y1 = box
    hom = cv2.getPerspectiveTransform((tq - [x0, y0]).astype(np.float32), sq.astype(np.float32))
    # hom maps target-box pixels to texture pixels: sample with the inverse-map flag
    drawn = cv2.warpPerspective(tex, hom, (x1 - x0, y1 - y0), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                                borderMode=cv2.BORDER_REPLICATE)
    if drawn.ndim == 2:
        drawn = drawn[..., None]
    sub = qm[y0:y1, x0:x1]
    out[y0:y1, x0:x1][sub] = drawn[sub]
    return out, qm


def ring_mask(polygon: np.ndarray, shape: tuple[int, int], inner: float, outer: float) -> np.ndarray:
    """Pixels more than ``inner`` and at most ``outer`` pixels away from a polygon's inside.

    Parameters
    ----------
    polygon : ndarray, shape (n, 2)
    shape : (int, int)
        ``(height, width)`` of the mask.
    inner, outer : float
        Distances in pixels (``0 <= inner < outer``).

    Returns
    -------
    ndarray, shape (h, w), bool
        Empty when the polygon has no area.
    """
    inside = polygon_mask(polygon, shape)
    if not inside.any():
        return inside
    dist = cv2.distanceTransform((~inside).astype(np.uint8), cv2.DIST_L2, 3)
    return (dist > inner) & (dist <= outer)
