"""A vectorised NumPy triangle rasteriser with a depth buffer.

The camera of this project is scaled-orthographic in pixel units (see
:mod:`vdub_studio.core.performance`), so screen-space barycentrics are the
surface barycentrics and attributes interpolate linearly in the image. No GL
context is needed: all triangles are scan-converted at once (one exact pixel
span per triangle and row, expanded to pixels with NumPy), and a z-buffer
(``np.minimum.at``) keeps the nearest candidate per pixel. The work is
proportional to the covered area, not to the frame size (callers crop to a
region of interest by offsetting the vertices and passing its size).

Conventions
-----------
- Pixel ``(row, col)`` has its centre at ``x = col, y = row`` (the convention of
  ``cv2.remap``).
- ``vertices_px[:, 2]`` is depth; *smaller is nearer* (MediaPipe's convention).
- A pixel centre exactly on an edge shared by two triangles goes to either one;
  both give the same interpolated attributes on a continuous mesh.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vdub_studio.render import _raster_jit as _jit

__all__ = ["RasterBuffers", "rasterise", "interpolate"]

#: Candidate pixels processed per chunk (bounds temporary memory for large faces).
_CHUNK = 1 << 20
#: Scan with the compiled kernels of :mod:`vdub_studio.render._raster_jit` when numba is
#: installed (the same pixels and values as the NumPy scan, bit for bit; tested).
USE_JIT = True


@dataclass(frozen=True)
class RasterBuffers:
    """Per-pixel buffers of one rasterised mesh.

    Attributes
    ----------
    triangle : ndarray, shape (h, w), int32
        Index of the visible triangle, ``-1`` where no triangle covers the pixel.
    barycentric : ndarray, shape (h, w, 3), float32
        Barycentric weights of the pixel centre in that triangle (0 where uncovered).
    depth : ndarray, shape (h, w), float32
        Interpolated depth (``inf`` where uncovered).
    mask : ndarray, shape (h, w), bool
        ``triangle >= 0``.
    attributes : ndarray, shape (h, w, k), float32, or None
        Per-vertex attributes interpolated with the barycentrics (0 where uncovered).
    bbox : tuple of int
        ``(x0, y0, x1, y1)``, half-open pixel box holding every covered pixel
        (empty box ``(0, 0, 0, 0)`` when nothing is covered).
    """

    triangle: np.ndarray
    barycentric: np.ndarray
    depth: np.ndarray
    mask: np.ndarray
    attributes: np.ndarray | None
    bbox: tuple[int, int, int, int]

    @property
    def shape(self) -> tuple[int, int]:
        """``(height, width)``."""
        return self.triangle.shape  # type: ignore[return-value]


def _validate(vertices_px, triangles, width, height, attributes):
    v = np.asarray(vertices_px, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] not in (2, 3):
        raise ValueError(f"vertices_px must have shape (v, 3), got {v.shape}")
    if v.shape[1] == 2:
        v = np.concatenate([v, np.zeros((len(v), 1))], axis=1)
    t = np.asarray(triangles)
    if t.ndim != 2 or t.shape[1] != 3 or not np.issubdtype(t.dtype, np.integer):
        raise ValueError(f"triangles must be an integer array of shape (t, 3), got {t.dtype} {t.shape}")
    if t.size and (t.min() < 0 or t.max() >= len(v)):
        raise ValueError(f"triangles index vertices outside 0..{len(v) - 1}")
    if int(width) <= 0 or int(height) <= 0:
        raise ValueError(f"width and height must be positive, got {width}x{height}")
    if not np.isfinite(v[t.ravel()] if t.size else v).all():   # the vertices the triangles use (no sort)
        raise ValueError("vertices_px holds NaN or infinite coordinates")
    a = None
    if attributes is not None:
        a = np.asarray(attributes, dtype=np.float32)
        if a.ndim == 1:
            a = a[:, None]
        if a.ndim != 2 or a.shape[0] != len(v):
            raise ValueError(f"attributes must have shape ({len(v)}, k), got {np.shape(attributes)}")
    return v, t.astype(np.int64), int(width), int(height), a


def _triangle_planes(v: np.ndarray, t: np.ndarray):
    """Affine barycentric and depth planes per triangle (screen space)."""
    p0, p1, p2 = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
    # 2x signed area; l0 = ((p1-p) x (p2-p)) / area2, affine in (x, y).
    area2 = (p1[:, 0] - p0[:, 0]) * (p2[:, 1] - p0[:, 1]) - (p2[:, 0] - p0[:, 0]) * (p1[:, 1] - p0[:, 1])
    ok = np.abs(area2) > 1e-12
    inv = np.where(ok, 1.0 / np.where(ok, area2, 1.0), 0.0)

    def plane(a, b):  # weight of the vertex opposite edge a->b
        ax = (a[:, 1] - b[:, 1]) * inv
        by = (b[:, 0] - a[:, 0]) * inv
        c = (a[:, 0] * b[:, 1] - b[:, 0] * a[:, 1]) * inv
        return ax, by, c

    l0 = plane(p1, p2)
    l1 = plane(p2, p0)
    z = (p0[:, 2], p1[:, 2], p2[:, 2])
    # depth plane: z = sum_k l_k z_k, with l2 = 1 - l0 - l1
    zx = l0[0] * (z[0] - z[2]) + l1[0] * (z[1] - z[2])
    zy = l0[1] * (z[0] - z[2]) + l1[1] * (z[1] - z[2])
    zc = l0[2] * (z[0] - z[2]) + l1[2] * (z[1] - z[2]) + z[2]
    return ok, np.stack([*l0, *l1, zx, zy, zc], axis=1)


def rasterise(
    vertices_px: np.ndarray,
    triangles: np.ndarray,
    *,
    width: int,
    height: int,
    attributes: np.ndarray | None = None,
) -> RasterBuffers:
    """Rasterise a triangle mesh given in pixel coordinates.

    Parameters
    ----------
    vertices_px : ndarray, shape (v, 3) or (v, 2)
        Vertex x, y in pixels and depth z (smaller is nearer; 0 when omitted).
    triangles : ndarray, shape (t, 3), int
        Vertex indices per triangle (either winding; no culling).
    width, height : int
        Size of the output buffers.
    attributes : ndarray, shape (v, k) or (v,), optional
        Per-vertex values (UV, normals, ...) to interpolate.

    Returns
    -------
    RasterBuffers
        Triangle ids, barycentrics, depth, mask and interpolated attributes.

    Examples
    --------
    >>> import numpy as np
    >>> v = np.array([[1.0, 1.0, 0.0], [8.0, 1.0, 0.0], [1.0, 8.0, 0.0]])
    >>> r = rasterise(v, np.array([[0, 1, 2]]), width=10, height=10)
    >>> int(r.mask.sum()), r.bbox
    (36, (1, 1, 9, 9))
    """
    v, t, w, h, attr = _validate(vertices_px, triangles, width, height, attributes)
    tri_map = np.full((h, w), -1, dtype=np.int32)
    bary = np.zeros((h, w, 3), dtype=np.float32)
    depth = np.full((h, w), np.inf, dtype=np.float32)
    attributes_out = None if attr is None else np.zeros((h, w, attr.shape[1]), dtype=np.float32)
    bbox = (0, 0, 0, 0)
    hit = _scan(v, t, w, h) if len(t) else None
    if hit is not None:
        (bx, by, bw, bh), tri_l, bary_l, depth_l, covered = hit
        box = np.s_[by:by + bh, bx:bx + bw]
        tri_map[box] = tri_l.reshape(bh, bw)
        for j in range(3):
            bary[box + (j,)] = bary_l[j].reshape(bh, bw)
        depth[box] = depth_l.reshape(bh, bw)
        if attr is not None:
            # uncovered box pixels have zero weights, so they interpolate to 0
            attributes_out[box] = _interp(attr, t, np.maximum(tri_l, 0), bary_l).reshape(bh, bw, -1)
        rows, cols = covered // bw, covered % bw
        bbox = (bx + int(cols.min()), by + int(rows.min()), bx + int(cols.max()) + 1, by + int(rows.max()) + 1)
    return RasterBuffers(
        triangle=tri_map,
        barycentric=bary,
        depth=depth,
        mask=tri_map >= 0,
        attributes=attributes_out,
        bbox=bbox,
    )


def _scan(v, t, w, h):
    """Scan-convert every triangle at once: spans per (triangle, row), then pixels.

    Returns ``None`` when nothing is covered, else the box ``(x0, y0, bw, bh)``
    spanning all candidate pixels, and flat per-box-pixel triangle ids (-1 none),
    barycentrics, depth (inf none) and the covered flat indices.
    """
    ok, planes = _triangle_planes(v, t)
    ys = v[t, 1]
    y0 = np.maximum(np.ceil(ys.min(axis=1)), 0).astype(np.int64)
    y1 = np.minimum(np.floor(ys.max(axis=1)), h - 1).astype(np.int64)
    if _jit.HAVE_NUMBA and USE_JIT:
        return _jit.scan(planes, ok, y0, y1, w)
    nrows = np.where(ok, np.maximum(y1 - y0 + 1, 0), 0)
    ids = np.nonzero(nrows)[0]
    if not ids.size:
        return None
    # one entry per (triangle, row)
    cnt = nrows[ids]
    rtri = np.repeat(ids, cnt)
    ry = (np.repeat(y0[ids] - np.cumsum(cnt) + cnt, cnt) + np.arange(int(cnt.sum()))).astype(np.float64)
    pl = planes[rtri]
    lo = np.zeros(len(rtri))
    hi = np.full(len(rtri), w - 1.0)
    for k in (0, 3):  # constraints l0 >= 0 and l1 >= 0
        _bound(pl[:, k], pl[:, k + 1] * ry + pl[:, k + 2], lo, hi)
    # l2 = 1 - l0 - l1 >= 0
    _bound(-(pl[:, 0] + pl[:, 3]), 1.0 - (pl[:, 1] + pl[:, 4]) * ry - (pl[:, 2] + pl[:, 5]), lo, hi)
    xs = np.ceil(lo)
    span = np.maximum(np.floor(hi) - xs + 1, 0).astype(np.int64)
    good = np.nonzero(span > 0)[0]
    if not good.size:
        return None
    rtri, ry, xs, span, pl = rtri[good], ry[good], xs[good], span[good], pl[good]
    bx, by = int(xs.min()), int(ry.min())
    bw = int((xs + span).max()) - bx
    bh = int(ry.max()) + 1 - by
    # expand spans to candidate pixels (chunked to bound memory); per-row values
    # in float64, per-pixel increments in float32
    ends = np.cumsum(span)
    rowpix = ((ry - by) * bw + (xs - bx)).astype(np.int64)
    z_row = (pl[:, 6] * xs + pl[:, 7] * ry + pl[:, 8]).astype(np.float32)
    l0_row = (pl[:, 0] * xs + pl[:, 1] * ry + pl[:, 2]).astype(np.float32)
    l1_row = (pl[:, 3] * xs + pl[:, 4] * ry + pl[:, 5]).astype(np.float32)
    dz, dl0, dl1 = (np.ascontiguousarray(pl[:, k], dtype=np.float32) for k in (6, 0, 3))
    rtri = rtri.astype(np.int32)
    zbuf = np.full(bw * bh, np.inf, dtype=np.float32)
    chunks = []
    s = 0
    while s < len(span):
        base = ends[s - 1] if s else 0
        e = max(int(np.searchsorted(ends, base + _CHUNK, side="right")), s + 1)
        sp = span[s:e]
        r = np.repeat(np.arange(s, e), sp)
        local = np.arange(int(sp.sum())) - (ends[r] - span[r] - base)
        pix = rowpix[r] + local
        lf = local.astype(np.float32)
        z = z_row[r] + dz[r] * lf
        np.minimum.at(zbuf, pix, z)
        chunks.append((pix, r, lf, z))
        s = e
    tri_l = np.full(bw * bh, -1, dtype=np.int32)
    for pix, r, lf, z in chunks:
        win = np.nonzero(z <= zbuf[pix])[0]
        tri_l[pix[win]] = rtri[r[win]]
    l0 = np.zeros(bw * bh, dtype=np.float32)
    l1 = np.zeros(bw * bh, dtype=np.float32)
    for pix, r, lf, z in chunks:
        # exactly one candidate per covered pixel: the one whose triangle was kept
        win = np.nonzero((z <= zbuf[pix]) & (tri_l[pix] == rtri[r]))[0]
        p, rw, lw = pix[win], r[win], lf[win]
        l0[p] = l0_row[rw] + dl0[rw] * lw
        l1[p] = l1_row[rw] + dl1[rw] * lw
    covered = np.nonzero(tri_l >= 0)[0]
    np.clip(l0, 0.0, 1.0, out=l0)
    np.clip(l1, 0.0, 1.0, out=l1)
    l2 = np.maximum(1.0 - l0 - l1, 0.0)
    l2[tri_l < 0] = 0.0
    bary_l = (l0, l1, l2)
    return (bx, by, bw, bh), tri_l, bary_l, zbuf, covered


def _bound(a, c, lo, hi, eps=1e-9) -> None:
    """Tighten ``lo <= x <= hi`` by the constraint ``a x + c >= -eps`` (in place)."""
    pos, neg = a > 0, a < 0
    safe = np.where(a == 0, 1.0, a)
    x = (-eps - c) / safe
    np.maximum(lo, np.where(pos, x, -np.inf), out=lo)
    np.minimum(hi, np.where(neg, x, np.inf), out=hi)
    # a == 0: all or nothing
    dead = (a == 0) & (c < -eps)
    hi[dead] = -1.0


def _interp(attr: np.ndarray, t: np.ndarray, tri: np.ndarray, bary: np.ndarray) -> np.ndarray:
    """Barycentric interpolation with 1-D gathers (much faster than row gathers)."""
    if _jit.HAVE_NUMBA and USE_JIT:
        return _jit.interp(attr, t, tri, bary if isinstance(bary, tuple) else tuple(bary[:, j] for j in range(3)))
    corners = [np.ascontiguousarray(t[:, j])[tri] for j in range(3)]
    weights = bary if isinstance(bary, tuple) else [np.ascontiguousarray(bary[:, j]) for j in range(3)]
    out = np.empty((len(tri), attr.shape[1]), dtype=np.float32)
    for k in range(attr.shape[1]):
        a = np.ascontiguousarray(attr[:, k], dtype=np.float32)
        out[:, k] = a[corners[0]] * weights[0] + a[corners[1]] * weights[1] + a[corners[2]] * weights[2]
    return out


def interpolate(raster: RasterBuffers, attributes: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Interpolate further per-vertex attributes with an existing raster.

    Parameters
    ----------
    raster : RasterBuffers
        The result of :func:`rasterise` for the same mesh.
    attributes : ndarray, shape (v, k)
        Per-vertex values.
    triangles : ndarray, shape (t, 3), int
        The triangles passed to :func:`rasterise`.

    Returns
    -------
    ndarray, shape (h, w, k), float32
        Interpolated values, 0 where no triangle covers the pixel.
    """
    a = np.asarray(attributes, dtype=np.float32)
    if a.ndim == 1:
        a = a[:, None]
    t = np.asarray(triangles, dtype=np.int64)
    h, w = raster.shape
    out = np.zeros((h * w, a.shape[1]), dtype=np.float32)
    covered = np.nonzero(raster.mask.ravel())[0]
    if covered.size:
        if raster.triangle.max() >= len(t) or t.max() >= len(a):
            raise ValueError("attributes or triangles do not match the raster's mesh")
        out[covered] = _interp(a, t, raster.triangle.ravel()[covered],
                               raster.barycentric.reshape(-1, 3)[covered])
    return out.reshape(h, w, a.shape[1])
