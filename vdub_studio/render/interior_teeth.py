"""Teeth proxies of the mouth interior (paper 6.3): the teeth frame and the two billboards.

Once per shot :func:`best_teeth_frame` picks the target frame that shows the
teeth best and :func:`build_teeth_model` makes a :class:`TeethModel` of it: two
textured quads in the canonical frame behind the inner lips, the upper one
rigid with the head, the lower one moving with the chin of the synthesised
mesh. Per frame :func:`draw_proxies` projects them with the frame's pose
(``scale * X @ rotation.T + translation``) and draws them with
``cv2.warpPerspective`` over a dark cavity gradient (:func:`draw_cavity`), all
clipped to the synthesised inner-lip polygon. :mod:`vdub_studio.render.interior`
combines this with the other mode.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import cv2
import numpy as np

from vdub_studio.core.errors import NoFaceError
from vdub_studio.core.performance import FaceTrack
from vdub_studio.core.progress import Progress, null_progress
from vdub_studio.render.interior_warp import (
    fan_triangles,
    luma,
    polygon_box,
    polygon_mask,
    ring_mask,
    warp_quad,
)
from vdub_studio.core.face_geometry import (
    CLOSED_RATIO, INNER_CORNERS, INNER_LIPS, INNER_LOWER, INNER_UPPER, JAW_ANCHOR, MOUTH_CENTRE, inner_lip_gap,
    mouth_width,
)
from vdub_studio.render.mouth import project
from vdub_studio.render.raster import rasterise

__all__ = [
    "inner_lip_polygon",
    "teeth_score",
    "best_teeth_frame",
    "TeethModel",
    "build_teeth_model",
    "draw_cavity",
    "draw_proxies",
    "polygon_colours",
]

def inner_lip_polygon(vertices_px: np.ndarray) -> np.ndarray:
    """The inner-lip loop (:data:`~vdub_studio.core.face_geometry.INNER_LIPS` order) of a mesh in pixels.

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
    width = mouth_width(np.asarray(vertices_px, np.float64)[:, :2])
    box = polygon_box(poly, f.shape[1], f.shape[0], margin=int(0.4 * width) + 3)
    if box is None or width < 1.0:
        return 0.0
    x0, y0, x1, y1 = box
    pc, shape = poly - [x0, y0], (y1 - y0, x1 - x0)
    inside = cv2.erode(polygon_mask(pc, shape).astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
    if not inside.any():
        return 0.0
    ring = ring_mask(pc, shape, max(int(round(0.15 * width)), 1), max(int(round(0.4 * width)), 2))
    sub = f[y0:y1, x0:x1].astype(np.float32)
    lum = luma(sub)
    ref = float(np.median(lum[ring])) if ring.any() else float(lum.mean())
    mx, mn = sub.max(axis=2), sub.min(axis=2)
    chroma = (mx - mn) / np.maximum(mx, 1.0)
    teeth = inside & (lum > 0.9 * ref) & (chroma < 0.4)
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
        (:data:`~vdub_studio.core.face_geometry.JAW_ANCHOR` by default).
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
    wc = mouth_width(x)
    xl, xr = x[INNER_CORNERS[0], 0], x[INNER_CORNERS[1], 0]
    xl, xr = xl - 0.1 * (xr - xl), xr + 0.1 * (xr - xl)
    y_mid = x[list(MOUTH_CENTRE), 1].mean()
    y_top = x[list(INNER_UPPER), 1].max() + lip_margin * wc
    y_bot = x[list(INNER_LOWER), 1].min() - lip_margin * wc
    z = x[list(MOUTH_CENTRE), 2].mean() - float(depth_cm)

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
    lum = luma(px)
    dark = px[lum <= np.percentile(lum, 20)].mean(axis=0).astype(np.float32)
    core = cv2.erode(inside.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
    edge = inside & ~core
    rim = np.median(tex[edge] if edge.sum() >= 5 else px, axis=0).astype(np.float32)
    return dark, rim


def polygon_colours(frame: np.ndarray, polygon: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cavity and rim colours of a frame's own inner-lip opening.

    Parameters
    ----------
    frame : ndarray, shape (h, w, 3), uint8
    polygon : ndarray, shape (n, 2)
        Its inner-lip polygon in its pixels.

    Returns
    -------
    dark, rim : ndarray, shape (3,), float32 in [0, 1]
        The mean colour of the darkest fifth of the opening, and the median
        colour of its edge (see :attr:`TeethModel.cavity_colour` and
        :attr:`TeethModel.rim_colour`).
    """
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
