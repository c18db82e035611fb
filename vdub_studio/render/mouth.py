"""The render-mouth stage: draw the synthesised lower face into a frame.

Per frame (:func:`render_mouth`):

1. the original frame is warped so that the chin and neck follow the new jaw
   (:mod:`vdub_studio.render.jaw`);
2. the synthesised mesh (mouth-weighted triangles only) is rasterised inside a
   region of interest around the lower face, with texel-coordinate, normal and
   mouth-weight buffers (:mod:`vdub_studio.render.raster`);
3. its colour is ``albedo x SH shading x detail`` (:mod:`vdub_studio.render.lighting`),
   the albedo (times the detail ratio) fetched by one remap through the texel buffer;
4. it is blended in with a feathered mask, writing only inside the change region
   (:mod:`vdub_studio.render.composite`).

Before that, once per shot, the appearance is estimated from the target frames
(:func:`track_observations` feeds :func:`~vdub_studio.render.lighting.estimate_albedo_lighting`).

The mouth interior is drawn by a callable: the product passes
:func:`vdub_studio.render.interior.interior_fill` (through
:class:`~vdub_studio.pipeline.appearance.ShotRenderer`), whose default mode is
"retrieved" (the inner mouth of the retrieved frame, :mod:`vdub_studio.render.interior`).
Without one, ``interior="auto"`` (the fallback for callers with no interior
model) shows the jaw-warped original frame where the original mouth was open
too and a dark cavity colour where it was closed.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass

import cv2
import numpy as np

from vdub_studio.core.face_geometry import INNER_LIPS, JAW_CONTOUR, MOUTH_CENTRE
from vdub_studio.core.performance import FaceTrack
from vdub_studio.render.composite import change_region as _change_region
from vdub_studio.render.composite import IMAGE_DTYPES, composite, feather_mask, masked_copy, to_u8, to_unit
from vdub_studio.render.jaw import warp_box
from vdub_studio.render.lighting import normalize, sh_basis, vertex_normals
from vdub_studio.render.raster import rasterise
from vdub_studio.render.seam import blend_opening, extend_lips, polygon_coverage, rim_width_px, settle_rim
from vdub_studio.render.texture import TextureSpace, face_crop, unwrap

__all__ = [
    "mouth_opening",
    "mouth_triangles",
    "texel_box",
    "project",
    "camera_normals",
    "default_mouth_weight",
    "track_observations",
    "detail_ratio",
    "MouthRender",
    "MouthPatch",
    "render_mouth",
    "render_mouth_patch",
]

#: Face width of the canonical mesh in cm (for default sizes relative to the face).
_FACE_WIDTH_CM = 15.5


def mouth_opening(triangles: np.ndarray) -> np.ndarray:
    """Triangles that span the mouth opening (all three corners on the inner lips).

    The canonical mesh closes the mouth with a strip of such triangles; they
    have almost no area in UV space and must be neither unwrapped nor drawn:
    the mouth interior is rendered separately.

    Parameters
    ----------
    triangles : ndarray, shape (t, 3), int

    Returns
    -------
    ndarray, shape (t,), bool
    """
    t = np.asarray(triangles)
    return np.isin(t, INNER_LIPS).all(axis=1)


def mouth_triangles(triangles: np.ndarray, mouth_weight: np.ndarray) -> np.ndarray:
    """The triangles :func:`render_mouth` draws: a corner weighted at least 0.5, not the opening.

    Parameters
    ----------
    triangles : ndarray, shape (t, 3), int
    mouth_weight : ndarray, shape (v,)

    Returns
    -------
    ndarray, shape (m, 3), int
    """
    t = np.asarray(triangles)
    w = np.asarray(mouth_weight, np.float32)
    return t[(w[t].max(axis=1) >= 0.5) & ~mouth_opening(t)]


def texel_box(texel_coords: np.ndarray, triangles: np.ndarray, size: int) -> tuple[int, int, int, int] | None:
    """Half-open texel box ``(x0, y0, x1, y1)`` that bilinear sampling inside ``triangles`` reads.

    Texel coordinates inside a triangle are convex combinations of its
    corners', and bilinear sampling reads the two texels around each, so the
    box of the corners grown by one texel holds every texel a render of these
    triangles reads.

    Parameters
    ----------
    texel_coords : ndarray, shape (v, 2)
        Per-vertex texel coordinates (:attr:`TextureSpace.texel_coords`).
    triangles : ndarray, shape (m, 3), int
    size : int
        Texture side.

    Returns
    -------
    tuple of int, or None when there is no triangle

    Examples
    --------
    >>> texel_box(np.array([[2.5, 3.0], [6.2, 3.0], [4.0, 7.9]]), np.array([[0, 1, 2]]), 16)
    (1, 2, 8, 9)
    """
    t = np.asarray(triangles)
    if not t.size:
        return None
    c = np.asarray(texel_coords, np.float64)[np.unique(t)]
    x0, y0 = np.floor(c.min(axis=0)).astype(int) - 1
    x1, y1 = np.floor(c.max(axis=0)).astype(int) + 2
    return max(int(x0), 0), max(int(y0), 0), min(int(x1), int(size)), min(int(y1), int(size))


def project(canonical_vertices: np.ndarray, rotation: np.ndarray, scale: float,
            translation: np.ndarray) -> np.ndarray:
    """Canonical-frame vertices -> pixels: ``scale * X @ rotation.T + translation``.

    Parameters
    ----------
    canonical_vertices : ndarray, shape (v, 3)
    rotation : ndarray, shape (3, 3)
    scale : float
    translation : ndarray, shape (3,)

    Returns
    -------
    ndarray, shape (v, 3), float32
        x, y in pixels and depth (smaller is nearer).
    """
    x = np.asarray(canonical_vertices, dtype=np.float64)
    r = np.asarray(rotation, dtype=np.float64)
    return (float(scale) * x @ r.T + np.asarray(translation, dtype=np.float64)).astype(np.float32)


def camera_normals(canonical_vertices: np.ndarray, triangles: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """Outward vertex normals of a canonical-frame mesh, rotated into camera coordinates.

    Returns
    -------
    ndarray, shape (v, 3), float32
        Unit normals (x right, y down, z away from the camera).
    """
    n = vertex_normals(canonical_vertices, triangles)
    return normalize(n @ np.asarray(rotation, dtype=np.float32).T)


def default_mouth_weight(canonical_vertices: np.ndarray, *, inner_cm: float = 3.5,
                         outer_cm: float = 5.5) -> np.ndarray:
    """A lower-face weight per vertex: 1 near the mouth, 0 far from it.

    A stand-in for the face model's mouth mask
    (:func:`vdub_studio.synthesis.face_model.mouth_mask`) when none is at hand:
    a smoothstep of the distance to the mouth centre, shifted down to take in
    the chin.

    Parameters
    ----------
    canonical_vertices : ndarray, shape (468, 3)
        The rest shape (cm, y up).
    inner_cm, outer_cm : float
        Full weight within ``inner_cm``, none beyond ``outer_cm``.

    Returns
    -------
    ndarray, shape (468,), float32
    """
    v = np.asarray(canonical_vertices, dtype=np.float64)
    centre = v[list(MOUTH_CENTRE)].mean(axis=0) - np.array([0.0, 1.0, 0.0])
    d = np.linalg.norm((v - centre)[:, :2], axis=1)
    t = np.clip((outer_cm - d) / (outer_cm - inner_cm), 0.0, 1.0)
    return (t * t * (3 - 2 * t)).astype(np.float32)


def track_observations(frames: Iterable[tuple[int, np.ndarray]], track: FaceTrack,
                       texture_space: TextureSpace, *, with_index: bool = False) -> Iterator[tuple]:
    """Stream ``(texture, valid, normals)`` per valid tracked frame, for the ALS.

    Parameters
    ----------
    frames : iterable of (index, rgb uint8)
        The decoded target frames (as :func:`vdub_studio.media.iter_frames` yields them).
    track : FaceTrack
        Its capture.
    texture_space : TextureSpace
        Of the canonical mesh.
    with_index : bool, default False
        Yield ``(index, texture, valid, normals)`` instead.

    Yields
    ------
    texture : ndarray, shape (s, s, 3), float32 in [0, 1]
    valid : ndarray, shape (s, s), bool
    normals : ndarray, shape (s, s, 3), float32
        Unit texel normals in camera coordinates.
    """
    tris = texture_space.triangles
    opening = mouth_opening(tris)
    if opening.any():
        hole_texels = np.isin(texture_space.triangle, np.flatnonzero(opening))
    else:
        hole_texels = None
    for t, rgb in frames:
        if t >= track.n_frames or not track.valid[t] or track.interpolated[t]:
            continue
        # the face's box only: the cost follows the face, not the frame
        face, v_px = face_crop(rgb, track.landmarks[t, : len(texture_space.uv)])
        raster = rasterise(v_px, tris, width=face.shape[1], height=face.shape[0])
        tex, valid = unwrap(face, v_px, texture_space, raster=raster)
        if hole_texels is not None:
            valid &= ~hole_texels
            tex[hole_texels] = 0.0
        nrm = normalize(texture_space.sample(camera_normals(track.canonical[t], tris, track.rotation[t])))
        yield (t, tex, valid, nrm) if with_index else (tex, valid, nrm)


def detail_ratio(texture: np.ndarray, valid: np.ndarray, albedo: np.ndarray, normals: np.ndarray,
                 sh: np.ndarray, *, limits: tuple[float, float] = (0.2, 5.0)) -> np.ndarray:
    """What the Lambertian model does not explain: ``T / (albedo x shading)`` per texel.

    Parameters
    ----------
    texture, valid, normals
        One unwrapped frame (as :func:`track_observations` yields).
    albedo : ndarray, shape (s, s, 3)
    sh : ndarray, shape (9, 3)
    limits : (float, float)
        The ratio is clipped to this range.

    Returns
    -------
    ndarray, shape (s, s, 3), float32
        1 where the texel is invalid or unexplained (zero model colour).
    """
    model = np.asarray(albedo, np.float32) * (sh_basis(normals) @ np.asarray(sh, np.float32))
    ok = np.asarray(valid, bool)[..., None] & (model > 1e-4)
    ratio = np.where(ok, np.asarray(texture, np.float32) / np.where(ok, model, 1.0), 1.0)
    return np.clip(ratio, *limits).astype(np.float32)


@dataclass(frozen=True)
class MouthRender:
    """Result of :func:`render_mouth`.

    Attributes
    ----------
    frame : ndarray, shape (h, w, 3), uint8
        The composited frame; bit-identical to the input outside ``change_region``.
    roi : tuple of int
        ``(x0, y0, x1, y1)`` of the region that was processed; nothing outside it changed.
    roi_region : ndarray, shape (y1 - y0, x1 - x0), bool
        The change region inside ``roi`` (blend support plus jaw-warp support).
    roi_alpha : ndarray, shape (y1 - y0, x1 - x0), float32
        The blend weight of the rendered face inside ``roi``.

    The whole-frame ``change_region`` and ``alpha`` are made on request: an
    export never needs them, and at 1080p or more they cost more than the
    mouth (they grow with the frame, the mouth does not).
    """

    frame: np.ndarray
    roi: tuple[int, int, int, int]
    roi_region: np.ndarray
    roi_alpha: np.ndarray

    def _full(self, part: np.ndarray) -> np.ndarray:
        x0, y0, x1, y1 = self.roi
        out = np.zeros(self.frame.shape[:2], part.dtype)
        out[y0:y1, x0:x1] = part
        return out

    @property
    def change_region(self) -> np.ndarray:
        """Blend support plus jaw-warp support, shape (h, w), bool."""
        return self._full(self.roi_region)

    @property
    def alpha(self) -> np.ndarray:
        """Blend weight of the rendered face, shape (h, w), float32."""
        return self._full(self.roi_alpha)


_MESH_MEMO: dict = {}


def _mouth_mesh(triangles: np.ndarray, weight: np.ndarray, ts: TextureSpace):
    """``(mouth triangles, their vertices, their texel box)`` for a triangle list and a weight, memoised.

    The key is the content of both (a few kB hashed): the same pair gives the
    same answer, a changed weight a new one; a handful of entries is kept.
    """
    t = np.ascontiguousarray(triangles)
    key = (t.tobytes(), weight.tobytes(), ts.size, id(ts))
    hit = _MESH_MEMO.get(key)
    if hit is None or hit[0] is not ts:
        tris = mouth_triangles(t, weight)
        box = texel_box(ts.texel_coords, tris, ts.size) if len(tris) else None
        hit = (ts, tris, np.unique(tris), box)
        if len(_MESH_MEMO) >= 8:
            _MESH_MEMO.clear()
        _MESH_MEMO[key] = hit
    return hit[1], hit[2], hit[3]


@dataclass(frozen=True)
class MouthPatch:
    """Result of :func:`render_mouth_patch`: the rendered box of a frame.

    Attributes
    ----------
    patch : ndarray, shape (y1 - y0, x1 - x0, 3)
        The frame's pixels in ``roi`` after the render, of the type the frame
        source gave (uint8, uint16 or float32); the input's own outside
        ``roi_region``.
    roi : tuple of int
        ``(x0, y0, x1, y1)``; nothing outside it changes.
    roi_region : ndarray, shape (y1 - y0, x1 - x0), bool
        Where the patch may differ from the frame.
    roi_alpha : ndarray, shape (y1 - y0, x1 - x0), float32
        The blend weight of the rendered face.
    """

    patch: np.ndarray
    roi: tuple[int, int, int, int]
    roi_region: np.ndarray
    roi_alpha: np.ndarray


def _polygon_mask(points: np.ndarray, w: int, h: int) -> np.ndarray:
    """Filled polygon (sub-pixel vertices) as a boolean (h, w) mask."""
    m = np.zeros((h, w), np.uint8)
    pts = np.round(np.asarray(points, np.float64) * 16).astype(np.int32)
    cv2.fillPoly(m, [pts], 1, lineType=cv2.LINE_8, shift=4)
    return m.astype(bool)


def _box_of(mask: np.ndarray) -> tuple[slice, slice]:
    """Slices of the bounding box of a non-empty boolean mask."""
    rows = np.flatnonzero(mask.any(axis=1))
    cols = np.flatnonzero(mask[rows[0]:rows[-1] + 1].any(axis=0))
    return np.s_[rows[0]:rows[-1] + 1, cols[0]:cols[-1] + 1]


def _roi(points: np.ndarray, margin: float, w: int, h: int) -> tuple[int, int, int, int]:
    p = points[np.all(np.isfinite(points), axis=1)]
    x0 = max(int(np.floor(p[:, 0].min() - margin)), 0)
    y0 = max(int(np.floor(p[:, 1].min() - margin)), 0)
    x1 = min(int(np.ceil(p[:, 0].max() + margin)) + 1, w)
    y1 = min(int(np.ceil(p[:, 1].max() + margin)) + 1, h)
    return x0, y0, x1, y1


def _draw_opening(rendered: np.ndarray, covered: np.ndarray, inside: np.ndarray, background: np.ndarray,
                  sv: np.ndarray, ov: np.ndarray, off: np.ndarray, face_w: float, interior, interior_mask,
                  cavity_rgb) -> np.ndarray:
    """Draw the mouth opening into ``rendered`` (in place), anti-aliased against the lips; return the blend region.

    The interior is the filled background (a callable ``interior``), or for
    ``"auto"``/``"original"`` the (warped) original where the original mouth
    was open too and a dark cavity where the new mouth opens wider (no ghost of
    the old lips). The lips' inner rim is settled between the lips and the new
    interior, and the two are mixed by the opening's sub-pixel coverage
    (:mod:`vdub_studio.render.seam`).
    """
    rh, rw = covered.shape
    cover = polygon_coverage(sv[list(INNER_LIPS), :2] - off[:2], (rh, rw))
    opening = cover > 0
    if not opening.any():
        return inside
    rim = rim_width_px(face_w)
    pad = int(np.ceil(rim)) + 6
    rows, cols = np.flatnonzero(opening.any(axis=1)), np.flatnonzero(opening.any(axis=0))
    ob = np.s_[max(rows[0] - pad, 0):rows[-1] + 1 + pad, max(cols[0] - pad, 0):cols[-1] + 1 + pad]
    op = opening[ob]
    inner = to_unit(background[ob])
    if callable(interior):
        inner_known = interior_mask[ob] & op
    else:
        inner_known = op
        if interior == "auto":
            hole = (cover >= 0.5) & ~covered
            was_open = _polygon_mask(ov[list(INNER_LIPS), :2] - off[:2], rw, rh)
            if hole.sum() < 0.6 * was_open.sum():
                cavity = op  # a much smaller opening: the old teeth would be a ghost
            else:
                was_open = cv2.dilate(was_open.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
                cavity = op & ~was_open[ob]
            inner[cavity] = np.asarray(cavity_rgb, np.float32)
    lips = settle_rim(rendered[ob], covered[ob], op, inner, inner_known, rim_px=rim)
    lips, lips_known = extend_lips(lips, covered[ob], op)
    colour, drawn = blend_opening(lips, inner, cover[ob], lips_known, inner_known)
    masked_copy(rendered[ob], colour, drawn)   # rendered[ob][drawn] = colour[drawn], without the gathers
    out = inside.copy()
    out[ob] |= drawn & op
    return out


def _add_change(deep: np.ndarray, before8: np.ndarray, after8: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """``deep`` with the 8-bit change ``after8 - before8`` added where ``mask`` (its own low bits kept)."""
    out = deep.copy()
    if not mask.any():
        return out
    d = (after8[mask].astype(np.float32) - before8[mask].astype(np.float32)) * np.float32(1.0 / 255.0)
    if deep.dtype == np.uint16:
        out[mask] = np.clip(np.rint(deep[mask].astype(np.float32) + d * np.float32(65535.0)), 0, 65535)
    else:
        out[mask] = np.clip(deep[mask] + d, 0.0, 1.0)
    return out


def render_mouth_patch(
    read: Callable[[tuple[int, int, int, int]], np.ndarray],
    frame_size: tuple[int, int],
    *,
    original_vertices_px: np.ndarray,
    synth_vertices_px: np.ndarray,
    synth_normals: np.ndarray,
    texture_space: TextureSpace,
    albedo: np.ndarray,
    sh: np.ndarray,
    mouth_weight: np.ndarray,
    detail: np.ndarray | None = None,
    feather_px: float | None = None,
    jaw_falloff_px: float | None = None,
    strength: float = 1.0,
    color_match: str | None = None,
    interior: str | Callable[[np.ndarray, tuple[int, int]], tuple[np.ndarray, np.ndarray]] = "auto",
    cavity_rgb: tuple[float, float, float] = (0.12, 0.05, 0.05),
) -> MouthRender:
    """Render the synthesised lower face into the box of one frame that it changes.

    The frame itself is not needed: ``read(box)`` gives the pixels of the box the
    render works in (:attr:`MouthPatch.roi`), so a caller can keep the frame in
    its decoded form and convert only that box (:mod:`vdub_studio.media.planes`).

    Parameters
    ----------
    read : callable
        ``read((x0, y0, x1, y1)) -> ndarray (y1 - y0, x1 - x0, 3)``: the
        frame's RGB pixels in that box (never modified), ``uint8``, or for a
        source deeper than 8 bits ``uint16`` (full 16-bit scale) or ``float32``
        in [0, 1]. A deep box is warped and blended at its own depth and the
        patch comes back in its type: nothing of it passes through 8 bits but
        what the interior callable draws (it works in 8 bits; its change is
        added to the deep background).
    frame_size : (height, width)
        Of the frame.
    original_vertices_px : ndarray, shape (468, 3)
        The tracked mesh of this frame in pixels (the track's landmarks).
    synth_vertices_px : ndarray, shape (468, 3)
        The synthesised mesh projected with this frame's pose (:func:`project`).
    synth_normals : ndarray, shape (468, 3)
        Its unit normals in camera coordinates (:func:`camera_normals`).
    texture_space : TextureSpace
    albedo : ndarray, shape (s, s, 3)
        Per-texel albedo (``estimate_albedo_lighting``).
    sh : ndarray, shape (9, 3)
        The lighting of this frame.
    mouth_weight : ndarray, shape (468,)
        Per-vertex weight of the region to replace (the face model's mouth mask).
    detail : ndarray, shape (s, s, 3), optional
        Detail ratio texture (:func:`detail_ratio` of the retrieved frame); 1 when omitted.
    feather_px : float, optional
        Feather width; by default 4 % of the face width.
    jaw_falloff_px : float, optional
        Reach of the jaw warp around the new jaw line; by default 25 % of the face width.
    strength : float in [0, 1], default 1
        Interpolation between the original mouth (0: the frame is returned
        unchanged) and the synthesised one (1): the geometry (hence the jaw
        warp) moves that fraction of the way, and the rendered face is
        cross-faded in with that weight.
    color_match : {None, "mean_std", "poisson"}
        Seam colour matching (see :func:`~vdub_studio.render.composite.composite`).
    interior : {"auto", "original", "none"} or callable, default "auto"
        Inside the synthesised mouth opening (the inner-lip polygon), show the
        (jaw-warped) original frame; with ``"auto"``, paint a dark cavity
        instead where the original mouth was closed, or everywhere when the new
        opening is much smaller than the original one (the fallback without an
        interior model; the product passes a callable). ``"none"`` leaves the opening out of the
        blend (for meshes without the MediaPipe lip topology). A callable
        ``fill(background, origin) -> (filled, mask)`` draws the interior
        itself (e.g. around :func:`vdub_studio.render.interior.render_interior`):
        it receives the jaw-warped crop (uint8) and the crop's top-left corner
        ``(x0, y0)`` in frame pixels, and returns the crop with the opening
        filled and the boolean mask of the pixels it wrote (added to the
        change region); inside the synthesised opening the filled crop shows.
    cavity_rgb : (float, float, float)
        Colour of that cavity, in [0, 1].

    Returns
    -------
    MouthPatch
    """
    h, w = (int(v) for v in frame_size)
    ts = texture_space
    nv = len(ts.uv)
    ov = np.asarray(original_vertices_px, np.float32)[:nv]
    sv = np.asarray(synth_vertices_px, np.float32)
    sn = np.asarray(synth_normals, np.float32)
    wt = np.asarray(mouth_weight, np.float32)
    for name, a, shape in (("original_vertices_px", ov, (nv, 3)), ("synth_vertices_px", sv, (nv, 3)),
                           ("synth_normals", sn, (nv, 3)), ("mouth_weight", wt, (nv,))):
        if a.shape != shape:
            raise ValueError(f"{name} must have shape {shape}, got {a.shape}")
    if not (np.all(np.isfinite(ov)) and np.all(np.isfinite(sv))):
        raise ValueError("vertex positions hold NaN: render only frames with a valid face")
    alb = np.asarray(albedo, np.float32)
    if alb.shape != (ts.size, ts.size, 3):
        raise ValueError(f"albedo must have shape {(ts.size, ts.size, 3)}, got {alb.shape}")
    if detail is not None and np.shape(detail) != alb.shape:
        raise ValueError(f"detail must have shape {alb.shape}, got {np.shape(detail)}")
    if not 0.0 <= float(strength) <= 1.0:
        raise ValueError(f"strength must be within [0, 1], got {strength}")
    if not callable(interior) and interior not in ("auto", "original", "none"):
        raise ValueError(f"interior must be 'auto', 'original', 'none' or a callable, got {interior!r}")

    face_w = float(np.ptp(ov[:, 0]))
    feather = 0.04 * face_w if feather_px is None else float(feather_px)
    falloff = 0.25 * face_w if jaw_falloff_px is None else float(jaw_falloff_px)
    s = float(strength)
    # with strength < 1 the geometry moves only part of the way
    sv = ov + s * (sv - ov) if s < 1.0 else sv

    tris = ts.triangles
    # only triangles that reach the blend threshold can be drawn
    # what depends only on the mesh and the weights is worked out once per (triangles, weights) pair
    mouth_tris, used, mouth_texels = _mouth_mesh(tris, wt, ts)
    if not len(mouth_tris):
        raise ValueError("mouth_weight reaches 0.5 on no triangle: there is nothing to render")
    contour = list(JAW_CONTOUR)
    disp = float(np.linalg.norm(sv[contour, :2] - ov[contour, :2], axis=1).max())
    reach = max(falloff, 3.0 * disp) + disp + 2.0
    face_box = _roi(np.concatenate([sv[used, :2], ov[used, :2]]), 2.0, w, h)
    jaw_box = _roi(sv[contour, :2], reach, w, h)
    x0, y0 = min(face_box[0], jaw_box[0]), min(face_box[1], jaw_box[1])
    x1, y1 = max(face_box[2], jaw_box[2]), max(face_box[3], jaw_box[3])
    rw, rh = x1 - x0, y1 - y0
    off = np.array([x0, y0, 0.0], np.float32)

    crop = np.asarray(read((x0, y0, x1, y1)))
    if crop.dtype not in IMAGE_DTYPES or crop.shape != (rh, rw, 3):
        raise ValueError(f"the frame's box must be an {(rh, rw, 3)} uint8, uint16 or float32 image, got "
                         f"{crop.dtype} {crop.shape}")
    deep = crop.dtype != np.uint8
    background = crop.copy()
    warp_support = np.zeros((rh, rw), bool)
    field = warp_box(ov[contour, :2] - off[:2], sv[contour, :2] - off[:2], width=rw, height=rh,
                     falloff_px=falloff)
    if field is not None:
        (wx0, wy0, wx1, wy1), mx, my, moved = field
        wbox = np.s_[wy0:wy1, wx0:wx1]
        # where nothing moves the map is the identity on pixel centres, which remap reproduces exactly
        background[wbox] = cv2.remap(crop, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        warp_support[wbox] = moved

    interior_mask = None
    if callable(interior):
        background8 = to_u8(background) if deep else background
        filled, interior_mask = interior(background8, (x0, y0))
        filled = np.asarray(filled)
        interior_mask = np.asarray(interior_mask, dtype=bool)
        if filled.shape != background.shape or filled.dtype != np.uint8 or interior_mask.shape != (rh, rw):
            raise ValueError(f"the interior callable must return a uint8 {background.shape} crop and a "
                             f"{(rh, rw)} mask, got {filled.dtype} {filled.shape} and {interior_mask.shape}")
        background = _add_change(background, background8, filled, interior_mask) if deep else filled

    # Gouraud shading: SH irradiance is smooth, so per-vertex shading interpolates well
    vertex_shading = sh_basis(sn) @ np.asarray(sh, np.float32)
    attrs = np.concatenate([ts.texel_coords, vertex_shading, wt[:, None]], axis=1)
    # rasterise only the face's box (the ROI also holds the jaw warp's reach)
    fx0, fy0 = face_box[0] - x0, face_box[1] - y0
    fw, fh = face_box[2] - face_box[0], face_box[3] - face_box[1]
    r = rasterise(sv - np.array([face_box[0], face_box[1], 0.0], np.float32), mouth_tris, width=fw, height=fh,
                  attributes=attrs)
    rendered = np.zeros((rh, rw, 3), np.float32)
    alpha = np.zeros((rh, rw), np.float32)
    if r.mask.any():
        bx0, by0, bx1, by1 = r.bbox
        a = r.attributes[by0:by1, bx0:bx1]
        # texture only the texels the triangles read (uncovered pixels get zero shading)
        tx0, ty0, tx1, ty1 = mouth_texels
        sub = np.s_[ty0:ty1, tx0:tx1]
        tex = alb[sub] if detail is None else alb[sub] * np.asarray(detail, np.float32)[sub]
        colour = cv2.remap(tex, a[..., 0] - np.float32(tx0), a[..., 1] - np.float32(ty0),
                           cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        np.multiply(colour, a[..., 2:5], out=colour)
        rendered[fy0 + by0:fy0 + by1, fx0 + bx0:fx0 + bx1] = np.clip(colour, 0.0, 1.0, out=colour)
        covered = np.zeros((rh, rw), bool)
        covered[fy0:fy0 + fh, fx0:fx0 + fw] = r.mask
        inside = np.zeros((rh, rw), bool)
        inside[fy0:fy0 + fh, fx0:fx0 + fw] = r.mask & (r.attributes[..., 5] >= 0.5)
        if interior != "none":
            inside = _draw_opening(rendered, covered, inside, background, sv, ov, off, face_w, interior,
                                   interior_mask, cavity_rgb)
        alpha = feather_mask(inside, radius_px=feather)
    region = _change_region(alpha, warp_support if interior_mask is None else warp_support | interior_mask)
    patch = composite(crop, rendered, alpha, change_region=region, background=background,
                      strength=s, color_match=color_match)
    return MouthPatch(patch=patch, roi=(x0, y0, x1, y1), roi_region=region, roi_alpha=alpha * np.float32(s))


def render_mouth(frame: np.ndarray, **kwargs) -> MouthRender:
    """Render the synthesised lower face into one whole frame (:func:`render_mouth_patch` pasted in).

    Parameters
    ----------
    frame : ndarray, shape (h, w, 3), uint8
        The decoded target frame (never modified).
    **kwargs
        As for :func:`render_mouth_patch`.

    Returns
    -------
    MouthRender
    """
    f = np.asarray(frame)
    if f.dtype != np.uint8 or f.ndim != 3 or f.shape[2] != 3:
        raise ValueError(f"frame must be an (h, w, 3) uint8 image, got {f.dtype} {f.shape}")
    p = render_mouth_patch(lambda box: f[box[1]:box[3], box[0]:box[2]], f.shape[:2], **kwargs)
    x0, y0, x1, y1 = p.roi
    out = f.copy()
    out[y0:y1, x0:x1] = p.patch
    return MouthRender(frame=out, roi=p.roi, roi_region=p.roi_region, roi_alpha=p.roi_alpha)
