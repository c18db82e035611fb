"""The inner-lip seam: where the rendered lips meet the mouth interior.

Two faults made this boundary a hard, stair-stepped dark or light line when
the composite was watched large (docs/benchmarks.md, "inner-lip seam"):

1. *Aliasing.* A pixel was either lip (its centre inside a lip triangle) or
   interior (its centre inside the inner-lip polygon). :func:`polygon_coverage`
   gives each pixel the fraction of its area inside the opening instead, and
   :func:`blend_opening` mixes lip and interior colour by it, so the boundary
   sits at sub-pixel precision and moves smoothly from frame to frame.
2. *The old gap printed on the lips' rim.* The lips' texture at the inner
   contour comes from the target frames (the retrieved frames' detail), where
   the tracked contour lies up to a pixel off the visible lip edge: the last
   texels of the lips hold the dark gap (or the bright teeth) of the old
   mouth. Against a new interior they draw a line of their own.
   :func:`settle_rim` keeps each rim pixel between the lip colour just beyond
   the rim and the new interior next to it: a rim that darkens towards a dark
   mouth is a real edge and stays (replacing it by lip colour drew a light
   line and cost 1.5 dB of self-reenactment PSNR on the GRID clip), a rim
   darker or lighter than both sides is the old mouth and goes.

:func:`extend_lips` carries the lip colour into the opening's edge pixels so
that :func:`blend_opening` has both sides to mix there.

Everything here works on crops in pixel coordinates with pixel centres at
integer positions, like :mod:`vdub_studio.render.interior_warp`.
"""

from __future__ import annotations

import cv2
import numpy as np

from vdub_studio.render import _fill_jit
from vdub_studio.render import interior_warp
from vdub_studio.render.composite import masked_copy
from vdub_studio.render.interior_warp import fill_polygon, luma

__all__ = ["polygon_coverage", "settle_rim", "extend_lips", "blend_opening", "rim_width_px", "SUPERSAMPLE"]

#: Sub-samples per pixel side of :func:`polygon_coverage` (64 coverage levels).
SUPERSAMPLE = 8


def rim_width_px(face_width_px: float) -> float:
    """Width of the lips' inner rim that :func:`settle_rim` checks, for a face this wide.

    0.6 % of the face width, at least one pixel: 1.8 px on the 512 x 512 test
    clip (a 300 px face), where the dark rim of the lips' texture was 1-2 px
    wide (docs/benchmarks.md).

    Examples
    --------
    >>> rim_width_px(300.0), rim_width_px(50.0)
    (1.8, 1.0)
    """
    return max(1.0, round(0.006 * float(face_width_px), 3))


def polygon_coverage(polygon: np.ndarray, shape: tuple[int, int], *,
                     supersample: int = SUPERSAMPLE) -> np.ndarray:
    """Fraction of each pixel's area inside a polygon (even-odd rule).

    The polygon is filled (sub-sample centres inside, even-odd) on a grid
    ``supersample`` times finer than the pixels and averaged back, so a boundary at a sub-pixel position gives
    partial coverage and a slit thinner than a pixel gives a faint line (not
    nothing, and not a whole pixel).

    Parameters
    ----------
    polygon : ndarray, shape (n, 2)
        Vertices in pixels (pixel centres at integers), in loop order.
    shape : (int, int)
        ``(height, width)`` of the result.
    supersample : int, default :data:`SUPERSAMPLE`

    Returns
    -------
    ndarray, shape (h, w), float32 in [0, 1]

    Examples
    --------
    >>> c = polygon_coverage(np.array([[0.5, 0.5], [3.5, 0.5], [3.5, 2.0], [0.5, 2.0]]), (4, 5))
    >>> c[1].round(2).tolist()
    [0.0, 1.0, 1.0, 1.0, 0.0]
    >>> c[2].round(2).tolist(), float(c[0, 1])
    ([0.0, 0.5, 0.5, 0.5, 0.0], 0.0)
    """
    p = np.asarray(polygon, np.float64)
    if p.ndim != 2 or p.shape[1] < 2 or len(p) < 3 or not np.all(np.isfinite(p[:, :2])):
        raise ValueError(f"polygon must be a finite (n >= 3, 2) array, got shape {p.shape}")
    ss = int(supersample)
    if ss < 1:
        raise ValueError(f"supersample must be at least 1, got {supersample}")
    h, w = int(shape[0]), int(shape[1])
    out = np.zeros((h, w), np.float32)
    p = p[:, :2]
    x0 = max(int(np.floor(p[:, 0].min())) - 1, 0)
    y0 = max(int(np.floor(p[:, 1].min())) - 1, 0)
    x1 = min(int(np.ceil(p[:, 0].max())) + 2, w)
    y1 = min(int(np.ceil(p[:, 1].max())) + 2, h)
    if x1 <= x0 or y1 <= y0:
        return out
    # pixel j spans [j - 0.5, j + 0.5): its sub-sample k has its centre at (j - 0.5 + (k + 0.5) / ss),
    # which is the integer j * ss + k of the fine grid after q = (x - x0 + 0.5) * ss - 0.5
    q = ((p - [x0, y0]) + 0.5) * ss - 0.5
    if _fill_jit.HAVE_NUMBA and interior_warp.USE_JIT:   # the same counts, one fine row at a time
        cov = _fill_jit.coverage(q, x1 - x0, y1 - y0, ss)
    else:
        fine = fill_polygon(q, (x1 - x0) * ss, (y1 - y0) * ss)
        cov = fine.reshape(y1 - y0, ss, x1 - x0, ss).sum(axis=(1, 3), dtype=np.int32)
    out[y0:y1, x0:x1] = cov * np.float32(1.0 / (ss * ss))
    return out


def blend_opening(lip_colour: np.ndarray, interior: np.ndarray, coverage: np.ndarray, lip_known: np.ndarray,
                  interior_known: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mix lip and interior colour by the opening's coverage.

    Parameters
    ----------
    lip_colour : ndarray, shape (h, w, 3), float32
        Lip colour (valid where ``lip_known``).
    interior : ndarray, shape (h, w, 3), float32
        Interior colour (valid where ``interior_known``).
    coverage : ndarray, shape (h, w), float32 in [0, 1]
        :func:`polygon_coverage` of the inner-lip opening.
    lip_known, interior_known : ndarray, shape (h, w), bool
        (:func:`extend_lips` gives the lips' side.)

    Returns
    -------
    colour : ndarray, shape (h, w, 3), float32
        ``coverage x interior + (1 - coverage) x lips``; where only one side is
        known, that side.
    drawn : ndarray, shape (h, w), bool
        Pixels with a colour: the known lips, and the known interior where the
        coverage is positive.

    Examples
    --------
    >>> lip = np.full((1, 3, 3), 0.8, np.float32); inner = np.full((1, 3, 3), 0.2, np.float32)
    >>> cov = np.array([[0.0, 0.25, 1.0]], np.float32); yes = np.ones((1, 3), bool)
    >>> out, drawn = blend_opening(lip, inner, cov, yes, yes)
    >>> [round(float(v), 2) for v in out[0, :, 0]], drawn.tolist()
    ([0.8, 0.65, 0.2], [[True, True, True]])
    """
    c = np.asarray(coverage, np.float32)
    lk = np.asarray(lip_known, bool)
    ik = np.asarray(interior_known, bool)
    a = np.where(ik, np.where(lk, c, (c > 0).astype(np.float32)), 0.0).astype(np.float32)[..., None]
    out = np.asarray(lip_colour, np.float32) * (1.0 - a) + np.asarray(interior, np.float32) * a
    drawn = lk | (ik & (c > 0))
    return out.astype(np.float32, copy=False), drawn


def extend_lips(colour: np.ndarray, lips: np.ndarray, opening: np.ndarray, *,
                reach_px: float = 2.0) -> tuple[np.ndarray, np.ndarray]:
    """Lip colour carried into the opening's pixels next to the lips (where the coverage is partial).

    Parameters
    ----------
    colour : ndarray, shape (h, w, 3), float32
        Lip colour (valid where ``lips``).
    lips, opening : ndarray, shape (h, w), bool
    reach_px : float, default 2
        How far into the opening (about) the colour is carried.

    Returns
    -------
    colour : ndarray, shape (h, w, 3), float32
        A copy, with the lip colour (a Gaussian-weighted mean of the lips
        nearby) on the opening's pixels within reach.
    known : ndarray, shape (h, w), bool
        ``lips`` and the pixels filled.

    Examples
    --------
    >>> c = np.zeros((12, 2, 3), np.float32); c[:3] = 0.7
    >>> lips = np.zeros((12, 2), bool); lips[:3] = True
    >>> out, known = extend_lips(c, lips, ~lips)
    >>> round(float(out[3, 0, 0]), 2), bool(known[4, 0]), bool(known[11, 0])
    (0.7, True, False)
    """
    col = np.array(colour, np.float32, copy=True)
    lip = np.asarray(lips, bool)
    hole = np.asarray(opening, bool) & ~lip
    near, ok = _near_mean(col, lip, reach_px)
    add = hole & ok
    masked_copy(col, near, add)   # col[add] = near[add], without the gathers
    return col, lip | add


def _near_mean(colour: np.ndarray, source: np.ndarray, reach: float) -> tuple[np.ndarray, np.ndarray]:
    """Gaussian-weighted mean of ``colour`` over ``source`` pixels near each pixel, and where it is defined."""
    sigma = 1.0 + 0.25 * float(reach)
    k = 2 * (int(np.ceil(reach)) + 2) + 1
    w = source.astype(np.float32)
    num = cv2.GaussianBlur(colour * w[..., None], (k, k), sigma, borderType=cv2.BORDER_CONSTANT)
    den = cv2.GaussianBlur(w, (k, k), sigma, borderType=cv2.BORDER_CONSTANT)
    ok = den > 1e-3
    out = np.zeros_like(colour)
    np.divide(num, den[..., None], out=out, where=ok[..., None])   # the same quotients, no gathers
    return out, ok


def settle_rim(colour: np.ndarray, lips: np.ndarray, opening: np.ndarray, interior: np.ndarray,
               interior_known: np.ndarray, *, rim_px: float, tolerance: float = 0.03) -> np.ndarray:
    """Keep the lips' inner rim between the lip colour beyond it and the new interior (no line).

    A rim pixel whose luma lies between that of the lips just beyond the rim
    and that of the interior next to it is a plausible edge (the lips darken
    towards a dark mouth, the blur of the camera mixes them) and is kept. One
    darker than both, or lighter than both, is a line the old mouth left in
    the texture: it is moved to the nearer of the two colours, fully once it
    is ``tolerance`` (luma, 0-1) beyond it.

    Parameters
    ----------
    colour : ndarray, shape (h, w, 3), float32
        Rendered lip colour (valid where ``lips``).
    lips, opening : ndarray, shape (h, w), bool
        Lip pixels; pixels (partly) inside the inner-lip opening.
    interior : ndarray, shape (h, w, 3), float32
        The new interior colour (valid where ``interior_known``).
    interior_known : ndarray, shape (h, w), bool
    rim_px : float
        Lip pixels within this distance of the opening form the rim.
    tolerance : float, default 0.03

    Returns
    -------
    ndarray, shape (h, w, 3), float32
        A copy of ``colour`` with the rim settled.

    Examples
    --------
    >>> c = np.zeros((8, 2, 3), np.float32); c[:4] = 0.6; c[3] = 0.05  # a dark last lip row
    >>> lips = np.zeros((8, 2), bool); lips[:4] = True
    >>> hole = ~lips; inner = np.full((8, 2, 3), 0.3, np.float32)
    >>> out = settle_rim(c, lips, hole, inner, hole, rim_px=1.0)
    >>> round(float(out[3, 0, 0]), 2)  # raised to the darker side, the interior
    0.3
    """
    col = np.array(colour, np.float32, copy=True)
    lip = np.asarray(lips, bool)
    hole = np.asarray(opening, bool)
    ik = np.asarray(interior_known, bool) & hole
    if not rim_px > 0:
        raise ValueError(f"rim_px must be positive, got {rim_px}")
    if not (ik.any() and lip.any()):
        return col
    d = cv2.distanceTransform((~hole).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    rim = lip & (d <= rim_px)
    ring = lip & (d > rim_px) & (d <= rim_px + 1.5)
    lip_c, lok = _near_mean(col, ring, rim_px + 1.5)
    inn_c, iok = _near_mean(np.asarray(interior, np.float32), ik, rim_px + 1.5)
    sel = rim & lok & iok
    if not sel.any():
        return col
    x, a, b = col[sel], lip_c[sel], inn_c[sel]
    lx, la, lb = luma(x), luma(a), luma(b)
    dark = np.where((la <= lb)[:, None], a, b)
    light = np.where((la > lb)[:, None], a, b)
    lo, hi = np.minimum(la, lb), np.maximum(la, lb)
    w_dark = np.clip((lo - lx) / float(tolerance), 0.0, 1.0)[:, None]
    w_light = np.clip((lx - hi) / float(tolerance), 0.0, 1.0)[:, None]
    col[sel] = x + w_dark * (dark - x) + w_light * (light - x)
    return col
