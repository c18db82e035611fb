"""The mouth interior (paper 6.3): what shows inside the synthesised inner-lip opening.

Without it the (jaw-warped) original frame shows through the new opening: a
ghost of the old mouth wherever the new one opens wider or differently.
:func:`render_interior` fills the opening of one frame *before* the lips are
blended on top, and returns the pixels it wrote so that the composite's change
region (bit-identity outside it) stays correct.

Two modes
---------
``"retrieved"`` (the default)
    The inner-mouth region of the retrieved target frame ``i(t)`` (its own
    inner-lip polygon in its own frame) is warped piecewise-affinely onto the
    synthesised inner-lip polygon of frame ``t``
    (:func:`~vdub_studio.render.interior_warp.warp_polygon`), with a brightness
    match (the opening gain ratio and the lighting of the skin around the
    mouth).
``"proxies"``
    The paper's teeth proxies. Once per shot, :func:`best_teeth_frame` picks
    the target frame that shows the teeth best and :func:`build_teeth_model`
    makes a :class:`TeethModel` from it: two textured quads in the canonical
    frame behind the inner lips, the upper one rigid with the head, the lower
    one moving with the chin of the synthesised mesh. Per frame they are
    projected with the frame's pose (``scale * X @ rotation.T + translation``)
    and drawn with ``cv2.warpPerspective``, over a dark cavity gradient, all
    clipped to the synthesised inner-lip polygon.

In both modes the brightness scales with the opening (:func:`opening_gain`:
more open lets in more light). A closed mouth lets no light in: only the dark
seam between the lips is drawn (a polygon without area draws nothing).

Why ``"retrieved"`` is the default: on self-reenactment of the real clips
(``tests/integration/test_interior_real.py``: the inner mouth of frame ``t`` is
filled from elsewhere and compared with its true interior inside its inner-lip
polygon; mean PSNR over the open frames, in brackets after a blur of 3 % of the
mouth width), another frame of the shot with the nearest inner-lip gap, at
least 3 frames away, reproduced the interior better than the teeth proxies:

=================  ==============  ================  ==============
clip               proxies         retrieved (gap)   cavity only
=================  ==============  ================  ==============
GRID, 360x288      21.7 (24.8) dB  27.6 (31.7) dB    22.1 (24.4) dB
HDTF, 512x512      9.5 (14.6) dB   10.4 (15.3) dB    8.4 (11.2) dB
=================  ==============  ================  ==============

A frame chosen by the nearest inner-lip *shape* instead (closer to what the
retrieval of docs/method.md section 5 matches) did better still on the 512x512 clip,
13.7 (19.8) dB. The retrieved frame shows a mouth of about the same shape, with
the tongue and as much of the teeth as that opening shows; two rigid
billboards from one frame cannot follow how much of the teeth the lips hide,
and on a GRID-sized mouth (40 px wide) they add little over a plain cavity.
The proxies remain the mode for when no retrieved frame is at hand; they are
also the steadier one: frame to frame, the interior of the retrieved frames
(picked per frame by inner-lip shape, without the retrieval's motion and
jump terms) changed 1.07x (GRID) and 1.21x (512x512) as much as the true
interior did, the proxies' 0.85x and 1.08x.

Integration
-----------
:func:`interior_fill` wraps :func:`render_interior` as the ``interior``
callable of :func:`~vdub_studio.render.mouth.render_mouth`, which draws it into
the jaw-warped crop before the lips are blended and adds its mask to the
change region. The opening must join the lips' blend mask (the feather then
runs at the outer edge of the mouth only, as ``render_mouth`` does): with the
feather ramping down at the inner-lip edge too, the old mouth shows through the
lips' inner rim (the old teeth under a newly closed mouth).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from vdub_studio.core.face_geometry import CLOSED_RATIO, INNER_LIPS
from vdub_studio.render.interior_teeth import (
    TeethModel,
    best_teeth_frame,
    build_teeth_model,
    draw_cavity,
    draw_proxies,
    inner_lip_polygon,
    polygon_colours,
    teeth_score,
)
from vdub_studio.render.interior_warp import luma, polygon_area, polygon_box, ring_mask, warp_polygon

__all__ = [
    "INTERIOR_REACH",
    "interior_source",
    "INTERIOR_MODES",
    "DEFAULT_MODE",
    "inner_lip_polygon",
    "opening_gain",
    "teeth_score",
    "best_teeth_frame",
    "TeethModel",
    "build_teeth_model",
    "draw_cavity",
    "draw_proxies",
    "draw_retrieved",
    "surround_luma",
    "retrieved_crop",
    "InteriorRender",
    "render_interior",
    "interior_fill",
]

#: Accepted values of ``render_interior(mode=...)``.
INTERIOR_MODES = ("proxies", "retrieved")
#: The better mode on the real clips (see the module docstring).
DEFAULT_MODE = "retrieved"


def opening_gain(opening: float, *, reference: float, exponent: float = 0.25, floor: float = 0.5,
                 ceiling: float = 1.25) -> float:
    """Brightness of an interior at ``opening`` relative to one seen at ``reference``.

    The light that reaches the inside of the mouth grows with the opening; the
    gain is ``(opening / reference) ** exponent``, clipped to ``[floor, ceiling]``,
    and 0 for a closed mouth (``opening <= CLOSED_RATIO``). The default exponent
    of 0.25 fitted the real clips best (self-reenactment PSNR of the proxies,
    summed over the GRID and the 512x512 clip, for exponents 0, 0.25 and 0.5).

    Parameters
    ----------
    opening, reference : float
        Inner-lip gaps (:func:`~vdub_studio.core.face_geometry.inner_lip_gap`, unit-free)
        of the frame drawn and of the frame whose interior is drawn.
    exponent : float, default 0.25
        How fast the brightness grows with the opening.
    floor, ceiling : float
        Limits of the gain of an open mouth.

    Returns
    -------
    float

    Examples
    --------
    >>> opening_gain(0.2, reference=0.2), opening_gain(0.0, reference=0.2)
    (1.0, 0.0)
    >>> opening_gain(0.1, reference=0.2) < opening_gain(0.15, reference=0.2) < 1.0
    True
    """
    if not (np.isfinite(opening) and np.isfinite(reference)):
        raise ValueError(f"opening and reference must be finite, got {opening} and {reference}")
    if not 0.0 <= floor <= 1.0 <= ceiling:
        raise ValueError(f"need 0 <= floor <= 1 <= ceiling, got {floor} and {ceiling}")
    if opening <= CLOSED_RATIO:
        return 0.0
    ratio = float(opening) / max(float(reference), CLOSED_RATIO)
    return float(np.clip(ratio ** float(exponent), floor, ceiling))


def _around(img: np.ndarray, poly: np.ndarray) -> float:
    """Median luma of the ring of skin around a mouth polygon (NaN when it has too few pixels)."""
    width = float(np.ptp(poly[:, 0]))
    ring = ring_mask(poly, img.shape[:2], max(int(round(0.2 * width)), 1), max(int(round(0.5 * width)), 2))
    idx = np.flatnonzero(ring)  # a flat gather: faster than a boolean one on an image
    return float(np.median(luma(img.reshape(-1, img.shape[-1])[idx]))) if idx.size >= 8 else np.nan


def _brightness_match(frame: np.ndarray, polygon: np.ndarray, source: np.ndarray, source_polygon: np.ndarray,
                      limits: tuple[float, float] = (0.7, 1.4), source_luma: float | None = None) -> float:
    """Ratio of the median luma around the two mouths (the lighting of frame ``t`` over the source's)."""
    a = _around(frame, polygon)
    b = _around(source, source_polygon) if source_luma is None else float(source_luma)
    if not (np.isfinite(a) and np.isfinite(b)) or b <= 0:
        return 1.0
    return float(np.clip(a / b, *limits))


def _source_box(source: np.ndarray, source_polygon: np.ndarray, dilate_px: int) -> tuple[int, int, int, int]:
    box = polygon_box(source_polygon, source.shape[1], source.shape[0], margin=_margin(source_polygon, dilate_px))
    if box is None:
        raise ValueError("retrieved_inner_lip_px lies outside retrieved_frame")
    return box


def retrieved_crop(frame: np.ndarray, inner_lip_px: np.ndarray, *, dilate_px: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """The part of a retrieved frame that ``render_interior`` reads, with the polygon in its pixels.

    Passing the crop and polygon as ``retrieved_frame`` and
    ``retrieved_inner_lip_px`` draws the same interior as the whole frame
    does, so a caller may keep crops instead of whole frames.

    Parameters
    ----------
    frame : ndarray, shape (h, w, 3), uint8
    inner_lip_px : ndarray, shape (20, 2)
        The frame's inner-lip polygon.
    dilate_px : int, default 1
        As passed to ``render_interior``.

    Returns
    -------
    crop : ndarray, uint8 (a copy)
    polygon : ndarray, shape (20, 2)
    """
    f = np.asarray(frame)
    poly = np.asarray(inner_lip_px, np.float64)[:, :2]
    x0, y0, x1, y1 = _source_box(f, poly, int(dilate_px))
    return f[y0:y1, x0:x1].copy(), poly - [x0, y0]


def surround_luma(frame: np.ndarray, inner_lip_px: np.ndarray, *, dilate_px: int = 1) -> float:
    """The median luma of the skin around a mouth, as ``render_interior`` measures a retrieved frame.

    ``render_interior`` scales a retrieved interior by the ratio of this
    brightness around the two mouths. It depends on the retrieved frame alone,
    so a caller drawing from the same frame again may compute it once and pass
    it as ``retrieved_luma``.

    Parameters
    ----------
    frame : ndarray, shape (h, w, 3), uint8
    inner_lip_px : ndarray, shape (20, 2)
        The frame's inner-lip polygon (:func:`inner_lip_polygon` of its landmarks).
    dilate_px : int, default 1
        As passed to ``render_interior``.

    Returns
    -------
    float
        NaN when the ring around the mouth has too few pixels.
    """
    f = np.asarray(frame)
    poly = np.asarray(inner_lip_px, np.float64)[:, :2]
    x0, y0, x1, y1 = _source_box(f, poly, int(dilate_px))
    return _around(f[y0:y1, x0:x1], poly - [x0, y0])


def draw_retrieved(shape: tuple[int, int], source: np.ndarray, source_polygon: np.ndarray, *,
                   polygon: np.ndarray, dilate_px: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """The inner mouth of another frame warped onto the synthesised inner-lip polygon (no gain applied).

    Parameters
    ----------
    shape : (int, int)
        ``(height, width)`` of the frame drawn into.
    source : ndarray, shape (hs, ws, 3), uint8
        The retrieved frame.
    source_polygon : ndarray, shape (20, 2)
        Its own inner-lip polygon in its pixels.
    polygon : ndarray, shape (20, 2)
        The synthesised inner-lip polygon in pixels of the frame drawn into.
    dilate_px : int, default 1

    Returns
    -------
    rgb : ndarray, shape (h, w, 3), float32 in [0, 1]
    mask : ndarray, shape (h, w), bool
    """
    src = np.asarray(source)
    if src.dtype != np.uint8 or src.ndim != 3 or src.shape[2] != 3:
        raise ValueError(f"retrieved_frame must be an (h, w, 3) uint8 image, got {src.dtype} {src.shape}")
    warped, mask = warp_polygon(src, source_polygon, polygon, shape=shape, dilate_px=dilate_px)
    return warped * (1.0 / 255.0), mask



#: Frames on each side of the retrieved frame searched for the best-matching inner lips.
INTERIOR_REACH = 6


def interior_source(retrieved: int, synth_canonical: np.ndarray, canonical: np.ndarray, valid: np.ndarray, *,
                    t: int, reach: int = INTERIOR_REACH) -> int:
    """The target frame whose inner mouth fills output frame ``t``.

    Near the retrieved frame ``i(t)`` (within ``reach``), the frame whose
    inner-lip contour (canonical, pose-free) is closest to the synthesised one:
    the retrieval keeps the choice coherent over time, the local search makes
    the teeth and tongue fit the new opening.

    Parameters
    ----------
    retrieved : int
        ``i(t)``.
    synth_canonical : ndarray, shape (468, 3)
        The synthesised mesh of frame ``t``.
    canonical : ndarray, shape (f, 468+, 3)
        The target's tracked canonical meshes.
    valid : ndarray, shape (f,), bool
    t : int
    reach : int

    Returns
    -------
    int
    """
    i = int(retrieved)
    n = len(valid)
    lo, hi = max(i - reach, 0), min(i + reach + 1, n)
    cand = np.arange(lo, hi)
    cand = cand[np.asarray(valid[lo:hi], bool)]
    if cand.size == 0:
        return t if valid[t] else i
    lips = list(INNER_LIPS)
    want = np.asarray(synth_canonical, np.float64)[lips, :2]
    have = np.asarray(canonical[cand][:, lips, :2], np.float64)
    cost = np.linalg.norm(have - want[None], axis=2).mean(axis=1)
    return int(cand[int(np.argmin(cost))])

@dataclass(frozen=True)
class InteriorRender:
    """Result of :func:`render_interior`.

    Attributes
    ----------
    frame : ndarray, shape (h, w, 3), uint8
        The frame with the opening filled; bit-identical to the input outside ``mask``.
    mask : ndarray, shape (h, w), bool
        The pixels written (add them to the composite's change region).
    gain : float
        The brightness factor applied.
    """

    frame: np.ndarray
    mask: np.ndarray
    gain: float


def render_interior(
    frame: np.ndarray,
    *,
    synth_inner_lip_px: np.ndarray,
    opening: float,
    mode: str = DEFAULT_MODE,
    teeth: TeethModel | None = None,
    synth_canonical: np.ndarray | None = None,
    rotation: np.ndarray | None = None,
    scale: float | None = None,
    translation: np.ndarray | None = None,
    retrieved_frame: np.ndarray | None = None,
    retrieved_inner_lip_px: np.ndarray | None = None,
    retrieved_opening: float | None = None,
    retrieved_luma: float | None = None,
    dilate_px: int = 1,
) -> InteriorRender:
    """Fill the synthesised mouth opening of one frame (before the lips are blended on top).

    Parameters
    ----------
    frame : ndarray, shape (h, w, 3), uint8
        The frame to draw into (the jaw-warped target frame); never modified.
    synth_inner_lip_px : ndarray, shape (20, 2)
        The synthesised inner-lip polygon in pixels, in
        :data:`~vdub_studio.core.face_geometry.INNER_LIPS` order
        (:func:`inner_lip_polygon` of the projected synthesised mesh).
    opening : float
        The synthesised inner-lip gap (:func:`~vdub_studio.core.face_geometry.inner_lip_gap`
        of the synthesised canonical mesh). At most ``CLOSED_RATIO`` (closed):
        no light gets in, and only the dark seam between the lips is drawn (the
        cavity gradient, no teeth), so that the old mouth does not show through
        the thin pixel polygon of closed lips; a polygon without area draws
        nothing.
    mode : {"retrieved", "proxies"}
        See the module docstring; :data:`DEFAULT_MODE` by default.
    teeth : TeethModel, optional
        Required by ``"proxies"``.
    synth_canonical : ndarray, shape (468, 3), optional
        The synthesised mesh in the canonical frame; required by ``"proxies"``.
    rotation, scale, translation : optional
        The frame's pose; required by ``"proxies"``.
    retrieved_frame : ndarray, shape (hs, ws, 3), uint8, optional
        The retrieved target frame ``i(t)``; required by ``"retrieved"``.
    retrieved_inner_lip_px : ndarray, shape (20, 2), optional
        Its own inner-lip polygon (its landmarks); required by ``"retrieved"``.
    retrieved_opening : float, optional
        Its inner-lip gap; when given, the brightness scales by
        ``opening_gain(opening, reference=retrieved_opening)``.
    retrieved_luma : float, optional
        :func:`surround_luma` of the retrieved frame, if already known (it is
        computed otherwise; the result is the same).
    dilate_px : int, default 1
        Also fill this many pixels around the polygon (under the lip edge).

    Returns
    -------
    InteriorRender
    """
    f = np.asarray(frame)
    if f.dtype != np.uint8 or f.ndim != 3 or f.shape[2] != 3:
        raise ValueError(f"frame must be an (h, w, 3) uint8 image, got {f.dtype} {f.shape}")
    poly = np.asarray(synth_inner_lip_px, np.float64)
    if poly.shape[:1] != (len(INNER_LIPS),) or poly.ndim != 2 or poly.shape[1] < 2:
        raise ValueError(f"synth_inner_lip_px must have shape ({len(INNER_LIPS)}, 2), got {poly.shape}")
    poly = poly[:, :2]
    if not np.all(np.isfinite(poly)):
        raise ValueError("synth_inner_lip_px holds NaN: render the interior only for frames with a face")
    if mode not in INTERIOR_MODES:
        raise ValueError(f"mode must be one of {INTERIOR_MODES}, got {mode!r}")
    if int(dilate_px) < 0:
        raise ValueError(f"dilate_px must be non-negative, got {dilate_px}")
    shape = f.shape[:2]
    if not np.isfinite(opening):
        raise ValueError(f"opening must be finite, got {opening}")
    closed = opening <= CLOSED_RATIO
    d = int(dilate_px)
    if mode == "proxies":
        if teeth is None or synth_canonical is None or rotation is None or scale is None or translation is None:
            raise ValueError("mode 'proxies' needs teeth, synth_canonical, rotation, scale and translation")
    else:
        if retrieved_frame is None or retrieved_inner_lip_px is None:
            raise ValueError("mode 'retrieved' needs retrieved_frame and retrieved_inner_lip_px")
        src = np.asarray(retrieved_frame)
        if src.dtype != np.uint8 or src.ndim != 3 or src.shape[2] != 3:
            raise ValueError(f"retrieved_frame must be an (h, w, 3) uint8 image, got {src.dtype} {src.shape}")
        src_poly = np.asarray(retrieved_inner_lip_px, np.float64)
        if src_poly.shape[:1] != (len(INNER_LIPS),) or src_poly.ndim != 2 or not np.all(np.isfinite(src_poly[:, :2])):
            raise ValueError(f"retrieved_inner_lip_px must be a finite ({len(INNER_LIPS)}, 2) polygon, "
                             f"got shape {src_poly.shape}")
        src_poly = src_poly[:, :2]
    h, w = f.shape[:2]
    # work in a window around the mouth (room for the dilation and the brightness ring)
    box = polygon_box(poly, w, h, margin=_margin(poly, d))
    if polygon_area(poly) < 1.0 or box is None:
        return InteriorRender(frame=f.copy(), mask=np.zeros((h, w), bool), gain=0.0)
    x0, y0, x1, y1 = box
    off = np.array([x0, y0], np.float64)
    crop, pc, shape = f[y0:y1, x0:x1], poly - off, (y1 - y0, x1 - x0)
    if mode == "proxies":
        if closed:
            rgb, mask = draw_cavity(shape, pc, teeth.cavity_colour, rim_colour=teeth.rim_colour, dilate_px=d)
            gain = 1.0
        else:
            shifted = np.asarray(translation, np.float64) - np.array([x0, y0, 0.0])
            rgb, mask = draw_proxies(shape, teeth, polygon=pc, synth_canonical=synth_canonical, rotation=rotation,
                                     scale=float(scale), translation=shifted, dilate_px=d)
            gain = opening_gain(float(opening), reference=teeth.opening)
    else:
        sx0, sy0, sx1, sy1 = _source_box(src, src_poly, d)
        scrop, spc = src[sy0:sy1, sx0:sx1], src_poly - [sx0, sy0]
        if closed:
            dark, rim = polygon_colours(scrop, spc)
            rgb, mask = draw_cavity(shape, pc, dark, rim_colour=rim, dilate_px=d)
            gain = 1.0
        else:
            rgb, mask = draw_retrieved(shape, scrop, spc, polygon=pc, dilate_px=d)
            gain = 1.0 if retrieved_opening is None else opening_gain(float(opening),
                                                                      reference=float(retrieved_opening))
        gain *= _brightness_match(crop, pc, scrop, spc, source_luma=retrieved_luma)
    out = f.copy()
    full = np.zeros((h, w), bool)
    if not mask.any():
        return InteriorRender(frame=out, mask=full, gain=0.0)
    out[y0:y1, x0:x1][mask] = np.clip(np.rint(rgb[mask] * (gain * 255.0)), 0, 255).astype(np.uint8)
    full[y0:y1, x0:x1] = mask
    return InteriorRender(frame=out, mask=full, gain=float(gain))


def _margin(polygon: np.ndarray, dilate_px: int) -> int:
    """Pixels around a mouth polygon that its interior rendering reads (ring of :func:`_brightness_match`)."""
    return int(np.ceil(0.5 * float(np.ptp(polygon[:, 0])))) + int(dilate_px) + 4


def interior_fill(
    *,
    synth_inner_lip_px: np.ndarray,
    opening: float,
    mode: str = DEFAULT_MODE,
    teeth: TeethModel | None = None,
    synth_canonical: np.ndarray | None = None,
    rotation: np.ndarray | None = None,
    scale: float | None = None,
    translation: np.ndarray | None = None,
    retrieved_frame: np.ndarray | None = None,
    retrieved_inner_lip_px: np.ndarray | None = None,
    retrieved_opening: float | None = None,
    retrieved_luma: float | None = None,
    dilate_px: int = 1,
) -> Callable[[np.ndarray, tuple[int, int]], tuple[np.ndarray, np.ndarray]]:
    """:func:`render_interior` as the ``interior`` callable of :func:`~vdub_studio.render.mouth.render_mouth`.

    ``render_mouth`` hands the callable its jaw-warped crop and the crop's
    top-left corner ``(x0, y0)``; the frame-pixel polygon and pose given here
    are shifted into the crop (the retrieved frame keeps its own pixels).

    Parameters
    ----------
    synth_inner_lip_px, opening, mode, teeth, synth_canonical, rotation, scale, translation,
    retrieved_frame, retrieved_inner_lip_px, retrieved_opening, retrieved_luma, dilate_px
        As for :func:`render_interior`, in pixels of the whole frame.

    Returns
    -------
    callable
        ``fill(background, origin) -> (filled, mask)``: the crop with the
        opening filled (uint8) and the boolean mask of the pixels written.

    Examples
    --------
    ``render_mouth(rgb, ..., interior=interior_fill(synth_inner_lip_px=inner_lip_polygon(sv),
    opening=inner_lip_gap(x), retrieved_frame=rgb_i, retrieved_inner_lip_px=poly_i))``
    """
    poly = np.asarray(synth_inner_lip_px, np.float64)
    shift_t = None if translation is None else np.asarray(translation, np.float64)

    def fill(background: np.ndarray, origin: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
        ox, oy = float(origin[0]), float(origin[1])
        res = render_interior(
            background, synth_inner_lip_px=poly[:, :2] - [ox, oy], opening=opening, mode=mode, teeth=teeth,
            synth_canonical=synth_canonical, rotation=rotation, scale=scale,
            translation=None if shift_t is None else shift_t - [ox, oy, 0.0],
            retrieved_frame=retrieved_frame, retrieved_inner_lip_px=retrieved_inner_lip_px,
            retrieved_opening=retrieved_opening, retrieved_luma=retrieved_luma, dilate_px=dilate_px,
        )
        return res.frame, res.mask

    return fill
