"""Compiled kernels for the mouth's box: polygon fill and coverage, the jaw warp's maps (numba, optional).

Each kernel does, value for value and bit for bit, what the NumPy code it
stands for does (the same float64 edge crossings in the same order, the same
float32 sums), without that code's temporary arrays, which were most of its
time on a 1080p mouth (docs/benchmarks.md, "Production picture"):

- :func:`fill_polygon`: ``interior_warp.fill_polygon`` (even-odd spans per row
  plus the boundary itself);
- :func:`coverage`: ``seam.polygon_coverage``'s fill of the supersampled grid
  and its sum back to pixels, one fine row at a time (no fine grid is held);
- :func:`jaw_maps`: the per-pixel part of ``jaw.warp_box`` (which pixels move,
  and the remap coordinates);
- :func:`weighted_mean`: ``detail.blend_details``' float64 weighted sum of the
  window's detail boxes, texel by texel (one pass, no float64 temporaries).

``VDUB_NO_NUMBA=1`` (or numba missing) keeps the NumPy versions; the tests
compare the two.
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

__all__ = ["HAVE_NUMBA", "fill_polygon", "coverage", "jaw_maps", "weighted_mean"]

#: As ``interior_warp._EDGE_EPS``.
_EDGE_EPS = 1e-9

if HAVE_NUMBA:

    @_numba.njit(cache=True, nogil=True)
    def _span(row, lo, hi, w):  # pragma: no cover - compiled
        c0 = np.ceil(lo - _EDGE_EPS)
        c1 = np.floor(hi + _EDGE_EPS) + 1
        c0 = min(max(c0, 0.0), float(w))
        c1 = min(max(c1, 0.0), float(w))
        for c in range(int(c0), int(c1)):
            row[c] = True

    @_numba.njit(cache=True, nogil=True)
    def _fill_row(row, r, ax, ay, bx, by, w, xs):  # pragma: no cover - compiled
        """Row ``r`` of the filled polygon into ``row`` (cleared first)."""
        for c in range(w):
            row[c] = False
        y = float(r)
        k = 0
        for e in range(len(ax)):
            flat = ay[e] == by[e]
            dy = 1.0 if flat else by[e] - ay[e]
            xc = ax[e] + (y - ay[e]) / dy * (bx[e] - ax[e])
            if not flat and ((ay[e] <= y and y < by[e]) or (by[e] <= y and y < ay[e])):
                xs[k] = xc
                k += 1
            if min(ay[e], by[e]) <= y and y <= max(ay[e], by[e]):   # the boundary itself
                if flat:
                    _span(row, min(ax[e], bx[e]), max(ax[e], bx[e]), w)
                else:
                    _span(row, xc, xc, w)
        srt = np.sort(xs[:k])
        for j in range(0, k - 1, 2):
            _span(row, srt[j], srt[j + 1], w)

    @_numba.njit(cache=True, nogil=True)
    def _fill(ax, ay, bx, by, w, h):  # pragma: no cover - compiled
        out = np.zeros((h, w), np.bool_)
        xs = np.empty(len(ax), np.float64)
        for r in range(h):
            _fill_row(out[r], r, ax, ay, bx, by, w, xs)
        return out

    @_numba.njit(cache=True, nogil=True)
    def _coverage(ax, ay, bx, by, w, h, ss):  # pragma: no cover - compiled
        """Counts of covered sub-samples per pixel of an (h, w) box (the fine grid is (h*ss, w*ss))."""
        cnt = np.zeros((h, w), np.int32)
        fw = w * ss
        row = np.zeros(fw, np.bool_)
        xs = np.empty(len(ax), np.float64)
        for fr in range(h * ss):
            _fill_row(row, fr, ax, ay, bx, by, fw, xs)
            r = fr // ss
            for c in range(fw):
                if row[c]:
                    cnt[r, c // ss] += 1
        return cnt

    @_numba.njit(cache=True, nogil=True)
    def _jaw_maps(fine, x0, y0, eps2):  # pragma: no cover - compiled
        bh, bw = fine.shape[0], fine.shape[1]
        map_x = np.empty((bh, bw), np.float32)
        map_y = np.empty((bh, bw), np.float32)
        moved = np.empty((bh, bw), np.bool_)
        for i in range(bh):
            py = np.float32(y0 + i)
            for j in range(bw):
                px = np.float32(x0 + j)
                dx = fine[i, j, 0]
                dy = fine[i, j, 1]
                m = (dx * dx + dy * dy) >= eps2
                moved[i, j] = m
                if m:
                    map_x[i, j] = px + dx
                    map_y[i, j] = py + dy
                else:
                    map_x[i, j] = px
                    map_y[i, j] = py
        return map_x, map_y, moved


    @_numba.njit(cache=True, nogil=True)
    def _weighted_mean(stack, weights, wsum):  # pragma: no cover - compiled
        k, n = stack.shape[0], stack.shape[1]
        out = np.empty(n, np.float32)
        for i in range(n):
            acc = weights[0] * np.float64(stack[0, i])
            for j in range(1, k):
                acc = acc + weights[j] * np.float64(stack[j, i])
            out[i] = np.float32(acc / wsum)
        return out


def _edges(p: np.ndarray):
    p = np.asarray(p, np.float64)
    ax, ay = np.ascontiguousarray(p[:, 0]), np.ascontiguousarray(p[:, 1])
    return ax, ay, np.concatenate([ax[1:], ax[:1]]), np.concatenate([ay[1:], ay[:1]])


def fill_polygon(p: np.ndarray, w: int, h: int) -> np.ndarray:
    """The compiled ``interior_warp.fill_polygon``: an (h, w) bool mask, the same pixels."""
    return _fill(*_edges(p), int(w), int(h))


def coverage(q: np.ndarray, w: int, h: int, ss: int) -> np.ndarray:
    """Covered sub-samples per pixel (int32, (h, w)) of the polygon ``q`` given on the ``ss``-times finer grid.

    ``fill_polygon(q, w * ss, h * ss).reshape(h, ss, w, ss).sum(axis=(1, 3))``, without the fine grid.
    """
    return _coverage(*_edges(q), int(w), int(h), int(ss))


def jaw_maps(fine: np.ndarray, x0: int, y0: int, eps: float):
    """``(map_x, map_y, moved)`` of ``jaw.warp_box`` from its interpolated displacement ``fine`` (bh, bw, 2)."""
    return _jaw_maps(np.ascontiguousarray(fine, np.float32), int(x0), int(y0), np.float32(eps * eps))


def weighted_mean(arrays: list[np.ndarray], weights: list[float], wsum: float) -> np.ndarray:
    """``(w0 a0 + w1 a1 + ...) / wsum`` summed in float64 in that order, as float32 (arrays of one shape)."""
    shape = arrays[0].shape
    stack = np.stack([np.ascontiguousarray(a, np.float32).reshape(-1) for a in arrays])
    return _weighted_mean(stack, np.asarray(weights, np.float64), float(wsum)).reshape(shape)
