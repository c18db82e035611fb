"""Compiled scan conversion for :mod:`vdub_studio.render.raster` (numba, optional).

The kernels do, pixel for pixel and bit for bit, what the NumPy scan of
``raster._scan`` and ``raster._interp`` do: the same spans per triangle and
row (the same float64 edge bounds), the same float32 increments along a span,
the same z-test (the nearest candidate, the later triangle on a tie) and the
same interpolation order. They only avoid the temporary arrays, which is most
of the NumPy version's time. ``VDUB_NO_NUMBA=1`` (or numba missing) keeps the
NumPy version; the tests compare the two.
"""

from __future__ import annotations

import os

import numpy as np

try:
    if os.environ.get("VDUB_NO_NUMBA"):
        raise ImportError("numba disabled by VDUB_NO_NUMBA")
    import numba as _numba
except ImportError:  # pragma: no cover - exercised only without numba
    _numba = None

HAVE_NUMBA = _numba is not None

__all__ = ["HAVE_NUMBA", "scan", "interp"]

_EPS = 1e-9

if HAVE_NUMBA:

    @_numba.njit(cache=True, nogil=True)
    def _spans(planes, ok, y0, y1, w):  # pragma: no cover - compiled
        """Per (triangle, row): the triangle, the row, the first column and the span length."""
        n = 0
        for i in range(len(ok)):
            if ok[i] and y1[i] >= y0[i]:
                n += y1[i] - y0[i] + 1
        tri = np.empty(n, np.int32)
        row = np.empty(n, np.int64)
        xs = np.empty(n, np.float64)
        span = np.empty(n, np.int64)
        m = 0
        for i in range(len(ok)):
            if not ok[i]:
                continue
            p = planes[i]
            for yy in range(y0[i], y1[i] + 1):
                ry = float(yy)
                lo = 0.0
                hi = w - 1.0
                # l0 >= 0, l1 >= 0, l2 = 1 - l0 - l1 >= 0 (as raster._bound, in the same order)
                for k in range(3):
                    if k == 0:
                        a = p[0]
                        c = p[1] * ry + p[2]
                    elif k == 1:
                        a = p[3]
                        c = p[4] * ry + p[5]
                    else:
                        a = -(p[0] + p[3])
                        c = 1.0 - (p[1] + p[4]) * ry - (p[2] + p[5])
                    if a > 0:
                        x = (-_EPS - c) / a
                        if x > lo:
                            lo = x
                    elif a < 0:
                        x = (-_EPS - c) / a
                        if x < hi:
                            hi = x
                    elif c < -_EPS:
                        hi = -1.0
                x0 = np.ceil(lo)
                s = np.floor(hi) - x0 + 1
                if s > 0:
                    tri[m] = i
                    row[m] = yy
                    xs[m] = x0
                    span[m] = np.int64(s)
                    m += 1
        return tri[:m], row[:m], xs[:m], span[:m]

    @_numba.njit(cache=True, nogil=True)
    def _fill(planes, tri, row, xs, span, bx, by, bw, bh):  # pragma: no cover - compiled
        zbuf = np.full(bw * bh, np.inf, np.float32)
        tri_l = np.full(bw * bh, -1, np.int32)
        l0 = np.zeros(bw * bh, np.float32)
        l1 = np.zeros(bw * bh, np.float32)
        for e in range(len(tri)):
            p = planes[tri[e]]
            ry = float(row[e])
            x = xs[e]
            z_row = np.float32(p[6] * x + p[7] * ry + p[8])
            l0_row = np.float32(p[0] * x + p[1] * ry + p[2])
            l1_row = np.float32(p[3] * x + p[4] * ry + p[5])
            dz = np.float32(p[6])
            dl0 = np.float32(p[0])
            dl1 = np.float32(p[3])
            base = (row[e] - by) * bw + (np.int64(x) - bx)
            for j in range(span[e]):
                lf = np.float32(j)
                z = z_row + dz * lf
                q = base + j
                # the nearest candidate; on a tie the later one (NumPy's last write wins)
                if z <= zbuf[q]:
                    zbuf[q] = z
                    tri_l[q] = tri[e]
                    l0[q] = l0_row + dl0 * lf
                    l1[q] = l1_row + dl1 * lf
        l2 = np.zeros(bw * bh, np.float32)
        one = np.float32(1.0)
        zero = np.float32(0.0)
        for q in range(bw * bh):
            if tri_l[q] >= 0:
                a = min(max(l0[q], zero), one)
                b = min(max(l1[q], zero), one)
                l0[q] = a
                l1[q] = b
                l2[q] = max(one - a - b, zero)
            else:
                l0[q] = zero
                l1[q] = zero
        return tri_l, l0, l1, l2, zbuf

    @_numba.njit(cache=True, nogil=True)
    def _interp_kernel(attr, t, tri, w0, w1, w2):  # pragma: no cover - compiled
        n, k = len(tri), attr.shape[1]
        out = np.empty((n, k), np.float32)
        for q in range(n):
            c0, c1, c2 = t[tri[q], 0], t[tri[q], 1], t[tri[q], 2]
            for j in range(k):
                out[q, j] = attr[c0, j] * w0[q] + attr[c1, j] * w1[q] + attr[c2, j] * w2[q]
        return out


def scan(planes: np.ndarray, ok: np.ndarray, y0: np.ndarray, y1: np.ndarray, w: int):
    """The compiled equivalent of the span expansion and z-test of ``raster._scan``.

    Returns ``None`` when nothing is covered, else ``((bx, by, bw, bh), tri_l,
    (l0, l1, l2), zbuf, covered)`` exactly as ``raster._scan``.
    """
    planes = np.ascontiguousarray(planes, np.float64)
    tri, row, xs, span = _spans(planes, np.ascontiguousarray(ok), np.ascontiguousarray(y0, np.int64),
                                np.ascontiguousarray(y1, np.int64), float(w))
    if not len(tri):
        return None
    bx, by = int(xs.min()), int(row.min())
    bw = int((xs + span).max()) - bx
    bh = int(row.max()) + 1 - by
    tri_l, l0, l1, l2, zbuf = _fill(planes, tri, row, xs, span, bx, by, bw, bh)
    covered = np.nonzero(tri_l >= 0)[0]
    return (bx, by, bw, bh), tri_l, (l0, l1, l2), zbuf, covered


def interp(attr: np.ndarray, t: np.ndarray, tri: np.ndarray, bary) -> np.ndarray:
    """The compiled equivalent of ``raster._interp`` (the same float32 sums in the same order)."""
    w0, w1, w2 = (np.ascontiguousarray(b, np.float32) for b in bary)
    return _interp_kernel(np.ascontiguousarray(attr, np.float32), np.ascontiguousarray(t, np.int64),
                          np.ascontiguousarray(tri, np.int64), w0, w1, w2)
