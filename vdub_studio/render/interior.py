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
(``tests/integration/test_interior_real.py``: the inner mouth of frame ``t``
filled from elsewhere and compared with its true interior inside its inner-lip
polygon, mean PSNR over the open frames), another frame of the shot with the
nearest inner-lip gap reproduced the interior better than the teeth proxies:

=====================  ==============  ================  ==============
clip                   proxies         retrieved (gap)   cavity only
=====================  ==============  ================  ==============
GRID 360x288           21.7 (24.3) dB  27.6 (31.8) dB    21.5 (23.4) dB
HDTF 512x512           9.4 (14.6) dB   10.4 (15.3) dB    8.4 (11.6) dB
=====================  ==============  ================  ==============

(in brackets: after a blur of 3 % of the mouth width; a frame retrieved by
the nearest inner-lip *shape* instead, as the retrieval does, gave 27.5 and
13.7 dB). The retrieved frame shows a mouth of about the same shape, with the
tongue and the teeth as that opening shows them, where two rigid billboards
from one frame cannot follow how much of the teeth the lips hide. The proxies
remain the mode for when no retrieved frame is at hand.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import cv2
import numpy as np

from vdub_studio.core.performance import FaceTrack
from vdub_studio.core.progress import Progress, null_progress
from vdub_studio.render.interior_warp import (
    fan_triangles,
    polygon_area,
    polygon_box,
    polygon_mask,
    warp_polygon,
    warp_quad,
)
from vdub_studio.render.mouth import INNER_LIPS, project
from vdub_studio.render.raster import rasterise
from vdub_studio.synthesis.lips import CLOSED_RATIO, INNER_LOWER, INNER_UPPER, MOUTH_CORNERS, inner_lip_gap

__all__ = [
    "INTERIOR_MODES",
    "DEFAULT_MODE",
    "JAW_ANCHOR",
    "inner_lip_polygon",
    "opening_gain",
    "teeth_score",
    "best_teeth_frame",
    "TeethModel",
    "build_teeth_model",
    "draw_cavity",
    "draw_proxies",
    "draw_retrieved",
    "InteriorRender",
    "render_interior",
]

#: Accepted values of ``render_interior(mode=...)``.
INTERIOR_MODES = ("proxies", "retrieved")
#: The better mode on the real clips (see the module docstring).
DEFAULT_MODE = "retrieved"
#: Chin vertices whose mean displacement moves the lower teeth with the jaw.
JAW_ANCHOR: tuple[int, ...] = (152, 148, 377, 175, 199)

#: ITU-R BT.601 luma weights.
_LUMA = np.array([0.299, 0.587, 0.114], dtype=np.float32)


def inner_lip_polygon(vertices_px: np.ndarray) -> np.ndarray:
    """The inner-lip loop (:data:`~vdub_studio.render.mouth.INNER_LIPS` order) of a mesh in pixels.

    Parameters
    ----------
    vertices_px : ndarray, shape (>=468, 2 or 3)
        Landmarks or a projected mesh.

    Returns
    -------
    ndarray, shape (20, 2), float64
    """
    v = np.asarray(vertices_px, dtype=np.float64)
    if v.ndim != 2 or v.shape[0] < 468 or v.shape[1] < 2:
        raise ValueError(f"vertices_px must have shape (468, 3), got {v.shape}")
    return v[list(INNER_LIPS), :2].copy()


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
        Inner-lip gaps (:func:`~vdub_studio.synthesis.lips.inner_lip_gap`, unit-free)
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


def _luma(rgb: np.ndarray) -> np.ndarray:
    return np.asarray(rgb, np.float32) @ _LUMA


def _mouth_width_px(vertices_px: np.ndarray) -> float:
    a, b = MOUTH_CORNERS
    return float(np.linalg.norm(np.asarray(vertices_px, np.float64)[b, :2] - np.asarray(vertices_px, np.float64)[a, :2]))


def _ring(polygon: np.ndarray, shape: tuple[int, int], inner: int, outer: int) -> np.ndarray:
    """Pixels more than ``inner`` and at most ``outer`` pixels from a polygon's inside."""
    inside = polygon_mask(polygon, shape)
    if not inside.any():
        return inside
    dist = cv2.distanceTransform((~inside).astype(np.uint8), cv2.DIST_L2, 3)
    return (dist > inner) & (dist <= outer)


def teeth_score(frame: np.ndarray, vertices_px: np.ndarray) -> float:
    """How well a frame shows the teeth: the area of teeth-like pixels in its mouth opening.

    Teeth are bright and nearly colourless: a pixel inside the inner-lip
    polygon (shrunk by a pixel) counts when its luma exceeds 0.9 of the median
    luma of the skin and lips around the mouth and its chroma
    ``(max - min) / max`` is below 0.4. The count is divided by the squared
    mouth width, so the score does not depend on the face's size.

    Parameters
    ----------
    frame : ndarray, shape (h, w, 3), uint8
    vertices_px : ndarray, shape (>=468, 2 or 3)
        The frame's landmarks in pixels.

    Returns
    -------
    float
        0 when the mouth is closed.
    """
    f = np.asarray(frame)
    if f.ndim != 3 or f.shape[2] != 3:
        raise ValueError(f"frame must be an (h, w, 3) image, got shape {f.shape}")
    poly = inner_lip_polygon(vertices_px)
    width = _mouth_width_px(vertices_px)
    inside = polygon_mask(poly, f.shape[:2])
    inside = cv2.erode(inside.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
    if not inside.any() or width < 1.0:
        return 0.0
    ring = _ring(poly, f.shape[:2], max(int(round(0.15 * width)), 1), max(int(round(0.4 * width)), 2))
    box = polygon_box(poly, f.shape[1], f.shape[0], margin=int(0.4 * width) + 2)
    x0, y0, x1, y1 = box
    sub = f[y0:y1, x0:x1].astype(np.float32)
    lum = _luma(sub)
    ref = float(np.median(lum[ring[y0:y1, x0:x1]])) if ring.any() else float(lum.mean())
    mx, mn = sub.max(axis=2), sub.min(axis=2)
    chroma = (mx - mn) / np.maximum(mx, 1.0)
    teeth = inside[y0:y1, x0:x1] & (lum > 0.9 * ref) & (chroma < 0.4)
    return float(teeth.sum()) / (width * width)


def _frontal_angle_deg(rotation: np.ndarray) -> np.ndarray:
    """Angle between each frame's face axis and the camera axis (degrees)."""
    r = np.asarray(rotation, np.float64)
    axis = r[:, :, 2]
    c = np.abs(axis[:, 2]) / np.maximum(np.linalg.norm(axis, axis=1), 1e-12)
    return np.degrees(np.arccos(np.clip(c, 0.0, 1.0)))


def best_teeth_frame(
    track: FaceTrack,
    frames: Iterable[tuple[int, np.ndarray]] | object,
    *,
    max_angle_deg: float = 20.0,
    min_opening_fraction: float = 0.5,
    progress: Progress | None = None,
) -> int:
    """The target frame that shows the teeth best (for the teeth proxies).

    Candidates are the valid, tracked (not interpolated), near-frontal frames
    with a moderate to wide opening: an inner-lip gap of at least
    ``min_opening_fraction`` of the shot's 95th percentile (and open at all).
    Among them the frame with the highest :func:`teeth_score` wins (ties: the
    wider opening). Only candidate frames are looked at; frames are streamed.

    Parameters
    ----------
    track : FaceTrack
        The target's capture.
    frames : iterable of (index, rgb uint8), or a reader
        The decoded target frames (:func:`vdub_studio.media.iter_frames`), or an
        object with a ``frame(t)`` method (:class:`vdub_studio.media.VideoReader`).
    max_angle_deg : float, default 20
        Largest angle between the face's axis and the camera's.
    min_opening_fraction : float, default 0.5
    progress : Progress, optional

    Returns
    -------
    int
        The frame index (the caller may override it with its own).

    Raises
    ------
    NoFaceError
        When the track has no valid frame.
    """
    from vdub_studio.core.errors import NoFaceError

    progress = progress or null_progress()
    ok = track.valid & ~track.interpolated
    if not ok.any():
        raise NoFaceError("The target track has no valid frame to take the teeth from.")
    gap = np.full(track.n_frames, -np.inf)
    gap[ok] = inner_lip_gap(track.canonical[ok])
    angle = np.full(track.n_frames, np.inf)
    angle[ok] = _frontal_angle_deg(track.rotation[ok])
    wide = float(np.percentile(gap[ok], 95))
    cand = ok & (angle <= max_angle_deg) & (gap >= max(min_opening_fraction * wide, CLOSED_RATIO))
    if not cand.any():
        cand = ok & (gap >= max(min_opening_fraction * wide, CLOSED_RATIO))
    if not cand.any():
        return int(np.flatnonzero(ok)[np.argmax(gap[ok])])
    wanted = np.flatnonzero(cand)
    scores: dict[int, float] = {}
    if hasattr(frames, "frame"):
        pairs: Iterable[tuple[int, np.ndarray]] = ((int(t), frames.frame(int(t))) for t in wanted)
    else:
        pairs = frames  # type: ignore[assignment]
    for t, rgb in pairs:
        t = int(t)
        if t >= track.n_frames or not cand[t]:
            continue
        scores[t] = teeth_score(rgb, track.landmarks[t])
        progress.update(len(scores), len(wanted), "looking for the teeth")
    if not scores:
        return int(wanted[np.argmax(gap[wanted])])
    return max(scores, key=lambda t: (scores[t], gap[t]))


@dataclass(frozen=True)
class TeethModel:
    """Teeth proxies of one shot, textured from its teeth frame.

    Attributes
    ----------
    frame_index : int
        The teeth frame.
    texture : ndarray, shape (ht, wt, 3), float32 in [0, 1]
        A crop of the teeth frame around its mouth.
    alpha : ndarray, shape (ht, wt), float32
        1 in the columns of the teeth frame's inner-lip opening (what the
        billboards may show), 0 beside it. Above and below the opening the
        texture continues its first and last pixel of each column.
    upper_quad, lower_quad : ndarray, shape (4, 3), float64
        The billboards' corners in the canonical frame (cm) of the teeth frame.
        The upper one stays there (rigid with the head); the lower one moves
        by the displacement of the ``anchor_vertices``.
    source_upper, source_lower : ndarray, shape (4, 2), float64
        The same corners in texture pixels.
    jaw_anchor : ndarray, shape (3,), float64
        Mean of the anchor vertices in the teeth frame (cm).
    anchor_vertices : tuple of int
        The vertices whose mean displacement moves the lower billboard
        (:data:`JAW_ANCHOR` by default).
    cavity_colour : ndarray, shape (3,), float32 in [0, 1]
        The dark colour of the teeth frame's mouth cavity.
    rim_colour : ndarray, shape (3,), float32 in [0, 1]
        The median colour along the edge of its opening (the shaded inside of the lips).
    opening : float
        The teeth frame's inner-lip gap (reference of :func:`opening_gain`).
    """

    frame_index: int
    texture: np.ndarray
    alpha: np.ndarray
    upper_quad: np.ndarray
    lower_quad: np.ndarray
    source_upper: np.ndarray
    source_lower: np.ndarray
    jaw_anchor: np.ndarray
    cavity_colour: np.ndarray
    rim_colour: np.ndarray
    opening: float
    anchor_vertices: tuple[int, ...] = JAW_ANCHOR


def build_teeth_model(track: FaceTrack, frame: np.ndarray, index: int, *, depth_cm: float = 0.3,
                      lip_margin: float = 0.15, anchor: tuple[int, ...] = JAW_ANCHOR) -> TeethModel:
    """Build the two teeth billboards from the teeth frame.

    Both quads span the inner mouth corners (78, 308) plus 10 % on each side
    and lie ``depth_cm`` behind the inner-lip midpoints. The upper one reaches
    from ``lip_margin`` mouth widths above the upper inner lip (hidden behind
    it) down to the middle of the opening, the lower one from there to below
    the lower inner lip. Their texture is the teeth frame itself, transparent
    outside its inner-lip opening.

    Parameters
    ----------
    track : FaceTrack
        The target's capture.
    frame : ndarray, shape (h, w, 3), uint8
        Frame ``index`` of the target (:func:`best_teeth_frame`).
    index : int
        Its index; must be a valid frame.
    depth_cm : float, default 0.3
    lip_margin : float, default 0.15
    anchor : tuple of int, default JAW_ANCHOR
        Vertices of the synthesised mesh that carry the lower teeth (the chin;
        the lower inner lip did no better on the real clips).

    Returns
    -------
    TeethModel
    """
    f = np.asarray(frame)
    if f.dtype != np.uint8 or f.ndim != 3 or f.shape[2] != 3:
        raise ValueError(f"frame must be an (h, w, 3) uint8 image, got {f.dtype} {f.shape}")
    t = int(index)
    if not 0 <= t < track.n_frames or not track.valid[t]:
        raise ValueError(f"teeth frame {index} is not a valid frame of the track")
    if not anchor or min(anchor) < 0 or max(anchor) >= 468:
        raise ValueError(f"anchor must name vertices of the 468-vertex mesh, got {anchor}")
    x = track.canonical[t].astype(np.float64)
    wc = float(np.linalg.norm(x[MOUTH_CORNERS[1]] - x[MOUTH_CORNERS[0]]))
    xl, xr = x[78, 0], x[308, 0]
    xl, xr = xl - 0.1 * (xr - xl), xr + 0.1 * (xr - xl)
    y_mid = 0.5 * (x[13, 1] + x[14, 1])
    y_top = x[list(INNER_UPPER), 1].max() + lip_margin * wc
    y_bot = x[list(INNER_LOWER), 1].min() - lip_margin * wc
    z = 0.5 * (x[13, 2] + x[14, 2]) - float(depth_cm)

    def quad(ya: float, yb: float) -> np.ndarray:
        return np.array([[xl, ya, z], [xr, ya, z], [xr, yb, z], [xl, yb, z]])

    upper, lower = quad(y_top, y_mid), quad(y_mid, y_bot)
    pose = (track.rotation[t], float(track.scale[t]), track.translation[t])
    su = project(upper, *pose)[:, :2].astype(np.float64)
    sl = project(lower, *pose)[:, :2].astype(np.float64)
    poly = inner_lip_polygon(track.landmarks[t])
    h, w = f.shape[:2]
    box = polygon_box(np.concatenate([su, sl, poly]), w, h, margin=3)
    if box is None:
        raise ValueError(f"the mouth of teeth frame {index} lies outside the frame")
    x0, y0, x1, y1 = box
    off = np.array([x0, y0], np.float64)
    tex = f[y0:y1, x0:x1].astype(np.float32) / 255.0
    inside = polygon_mask(poly - off, tex.shape[:2])
    cavity, rim = _cavity_colours(tex, inside)
    tex, alpha = _extend_columns(tex, inside)
    return TeethModel(
        frame_index=t, texture=tex, alpha=alpha,
        upper_quad=upper, lower_quad=lower, source_upper=su - off, source_lower=sl - off,
        jaw_anchor=x[list(anchor)].mean(axis=0), cavity_colour=cavity, rim_colour=rim,
        opening=float(inner_lip_gap(x)), anchor_vertices=tuple(int(i) for i in anchor),
    )


def _extend_columns(tex: np.ndarray, inside: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Extend the opening's pixels up and down each column (teeth run on behind the lips).

    When a frame's lips open further than the teeth frame's, the billboards
    show what lies just behind the teeth frame's lips: the teeth and gums,
    continued vertically from the last pixel of the opening in that column.
    Columns beside the opening stay transparent.
    """
    out = tex.copy()
    alpha = np.zeros(inside.shape, np.float32)
    cols = np.flatnonzero(inside.any(axis=0))
    if not cols.size:
        return out, alpha
    h = inside.shape[0]
    rows = np.arange(h)[:, None]
    sub = inside[:, cols]
    top = np.argmax(sub, axis=0)
    bot = h - 1 - np.argmax(sub[::-1], axis=0)
    src_row = np.clip(rows, top[None], bot[None])
    out[:, cols] = tex[src_row, cols[None]]
    alpha[:, cols] = 1.0
    return out, alpha


def _cavity_colours(tex: np.ndarray, inside: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The opening's dark colour (mean of its darkest fifth) and its rim colour (median of its edge).

    A dark red stands in for both when the opening is (almost) empty.
    """
    if inside.sum() < 5:
        c = np.array([0.16, 0.06, 0.06], np.float32)
        return c, c
    px = tex[inside]
    lum = px @ _LUMA
    dark = px[lum <= np.percentile(lum, 20)].mean(axis=0).astype(np.float32)
    core = cv2.erode(inside.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
    edge = inside & ~core
    rim = np.median(tex[edge] if edge.sum() >= 5 else px, axis=0).astype(np.float32)
    return dark, rim


def _polygon_colours(frame: np.ndarray, polygon: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cavity and rim colours of a frame's own inner-lip opening."""
    h, w = frame.shape[:2]
    box = polygon_box(polygon, w, h, margin=1)
    if box is None:
        return _cavity_colours(np.zeros((1, 1, 3), np.float32), np.zeros((1, 1), bool))
    x0, y0, x1, y1 = box
    inside = polygon_mask(np.asarray(polygon, np.float64) - [x0, y0], (y1 - y0, x1 - x0))
    return _cavity_colours(np.asarray(frame[y0:y1, x0:x1], np.float32) / 255.0, inside)


def draw_cavity(shape: tuple[int, int], polygon: np.ndarray, colour: np.ndarray, *,
                rim_colour: np.ndarray | None = None, dilate_px: int = 1,
                depth_falloff: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """A dark cavity gradient warped to an inner-lip polygon.

    The gradient is defined on the polygon's fan (0 at the vertex centroid, 1
    on the polygon), so it follows any contour: ``rim_colour`` at the lips,
    ``colour`` darkened by ``depth_falloff`` in the middle, the back of the
    mouth.

    Parameters
    ----------
    shape : (int, int)
        ``(height, width)`` of the frame.
    polygon : ndarray, shape (n, 2)
        The synthesised inner-lip polygon in pixels.
    colour : array-like, shape (3,)
        Cavity colour in [0, 1] (:attr:`TeethModel.cavity_colour`).
    rim_colour : array-like, shape (3,), optional
        Colour at the lips (:attr:`TeethModel.rim_colour`); ``colour`` when omitted.
    dilate_px : int, default 1
    depth_falloff : float in [0, 1], default 0.5

    Returns
    -------
    rgb : ndarray, shape (h, w, 3), float32
    mask : ndarray, shape (h, w), bool
    """
    p = np.asarray(polygon, np.float64)[:, :2]
    c = np.asarray(colour, np.float32).reshape(3)
    rc = c if rim_colour is None else np.asarray(rim_colour, np.float32).reshape(3)
    h, w = int(shape[0]), int(shape[1])
    radial = np.concatenate([np.ones(len(p)), [0.0]])[:, None]
    rgb = np.zeros((h, w, 3), np.float32)
    mask = polygon_mask(p, (h, w), dilate_px=dilate_px)
    box = polygon_box(p, w, h, margin=2 + dilate_px)
    if not mask.any() or box is None:
        return rgb, mask
    x0, y0, x1, y1 = box
    v = np.concatenate([p, p.mean(axis=0)[None]]) - [x0, y0]
    r = rasterise(v, fan_triangles(len(p)), width=x1 - x0, height=y1 - y0, attributes=radial)
    rad = np.where(r.mask, r.attributes[..., 0], 1.0)
    sub = mask[y0:y1, x0:x1]
    rad = np.clip(rad, 0.0, 1.0)[..., None]
    shade = rad * rc + (1.0 - rad) * (1.0 - float(depth_falloff)) * c
    rgb[y0:y1, x0:x1][sub] = shade[sub]
    return rgb, mask


def draw_proxies(shape: tuple[int, int], teeth: TeethModel, *, polygon: np.ndarray, synth_canonical: np.ndarray,
                 rotation: np.ndarray, scale: float, translation: np.ndarray,
                 dilate_px: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Cavity and teeth billboards of one frame, clipped to its inner-lip polygon (no gain applied).

    Parameters
    ----------
    shape : (int, int)
        ``(height, width)`` of the frame.
    teeth : TeethModel
    polygon : ndarray, shape (20, 2)
        The synthesised inner-lip polygon in pixels.
    synth_canonical : ndarray, shape (468, 3)
        The synthesised mesh in the canonical frame (moves the lower teeth).
    rotation, scale, translation
        The frame's pose.
    dilate_px : int, default 1

    Returns
    -------
    rgb : ndarray, shape (h, w, 3), float32 in [0, 1]
    mask : ndarray, shape (h, w), bool
    """
    sc = np.asarray(synth_canonical, np.float64)
    if sc.ndim != 2 or sc.shape[0] < 468 or sc.shape[1] != 3 or not np.all(np.isfinite(sc[list(teeth.anchor_vertices)])):
        raise ValueError(f"synth_canonical must be a finite (468, 3) mesh, got shape {sc.shape}")
    rgb, mask = draw_cavity(shape, polygon, teeth.cavity_colour, rim_colour=teeth.rim_colour, dilate_px=dilate_px)
    if not mask.any():
        return rgb, mask
    shift = sc[list(teeth.anchor_vertices)].mean(axis=0) - teeth.jaw_anchor
    rgba = np.concatenate([teeth.texture, teeth.alpha[..., None]], axis=2)
    # lower teeth first: the upper ones overlap them when the mouth closes
    for quad, src in ((teeth.lower_quad + shift, teeth.source_lower), (teeth.upper_quad, teeth.source_upper)):
        target = project(quad, rotation, scale, translation)[:, :2]
        drawn, m = warp_quad(rgba, src, target, clip=mask)
        if not m.any():
            continue
        a = drawn[m, 3:4]
        rgb[m] = rgb[m] * (1.0 - a) + drawn[m, :3] * a
    return rgb, mask


def _brightness_match(frame: np.ndarray, polygon: np.ndarray, source: np.ndarray, source_polygon: np.ndarray,
                      limits: tuple[float, float] = (0.7, 1.4)) -> float:
    """Ratio of the median luma around the two mouths (the lighting of frame ``t`` over the source's)."""
    def around(img, poly):
        width = float(np.ptp(poly[:, 0]))
        ring = _ring(poly, img.shape[:2], max(int(round(0.2 * width)), 1), max(int(round(0.5 * width)), 2))
        return float(np.median(_luma(img[ring]))) if ring.sum() >= 8 else np.nan

    a, b = around(frame, polygon), around(source, source_polygon)
    if not (np.isfinite(a) and np.isfinite(b)) or b <= 0:
        return 1.0
    return float(np.clip(a / b, *limits))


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
    dilate_px: int = 1,
) -> InteriorRender:
    """Fill the synthesised mouth opening of one frame (before the lips are blended on top).

    Parameters
    ----------
    frame : ndarray, shape (h, w, 3), uint8
        The frame to draw into (the jaw-warped target frame); never modified.
    synth_inner_lip_px : ndarray, shape (20, 2)
        The synthesised inner-lip polygon in pixels, in
        :data:`~vdub_studio.render.mouth.INNER_LIPS` order
        (:func:`inner_lip_polygon` of the projected synthesised mesh).
    opening : float
        The synthesised inner-lip gap (:func:`~vdub_studio.synthesis.lips.inner_lip_gap`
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
        sbox = polygon_box(src_poly, src.shape[1], src.shape[0], margin=_margin(src_poly, d))
        if sbox is None:
            raise ValueError("retrieved_inner_lip_px lies outside retrieved_frame")
        sx0, sy0, sx1, sy1 = sbox
        scrop, spc = src[sy0:sy1, sx0:sx1], src_poly - [sx0, sy0]
        if closed:
            dark, rim = _polygon_colours(scrop, spc)
            rgb, mask = draw_cavity(shape, pc, dark, rim_colour=rim, dilate_px=d)
            gain = 1.0
        else:
            rgb, mask = draw_retrieved(shape, scrop, spc, polygon=pc, dilate_px=d)
            gain = 1.0 if retrieved_opening is None else opening_gain(float(opening),
                                                                      reference=float(retrieved_opening))
        gain *= _brightness_match(crop, pc, scrop, spc)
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
