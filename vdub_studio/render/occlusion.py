"""Something in front of the mouth: find it, so that the composite keeps it (docs/user_guide.md, "Real footage").

A hand, a microphone or a glass in front of the mouth must stay in front of the
dubbed mouth. The test is the actor's own appearance: :func:`learn_mouth_look`
learns, in the face model's texture space, each texel's usual colour (the
median over frames of the shot) and how much it varies (a robust spread), and
re-learns them without the frames where much of the mouth region looked
different (so the look is that of the unoccluded frames). :func:`find_occluder`
then compares a frame's pixels over the tracked mouth region with that look
(after a per-frame gain for the light): pixels far outside their texel's usual
range belong to something else, unless they are mostly colours the actor's
mouth region shows elsewhere (lips rolled in show skin; a short run of such
frames is the actor's too, pipeline/footage.py). Each such blob (after removing specks) is
replaced by its convex hull, which also covers the occluder's own texture
and most of its part over the mouth opening (no texel there to compare
with); the pixels next to the hull that the test cannot judge (the opening,
beyond the region) are added, and the whole is grown by a small margin. The composite then keeps
those pixels exactly as they were (:func:`keep_original`).

An occluder of the same colour as the actor's skin or lips where it covers
them is not seen by this test; the capture's confidence (the landmarks jump or
leave the face's shape) and the face model's residual catch the frames where
it disturbs the tracking (pipeline/footage.py), and those frames fade to the
original as a whole.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterable
from dataclasses import dataclass

import cv2
import numpy as np

from vdub_studio.render.raster import rasterise

#: A pixel differs from its texel's look when its colour distance (RGB in [0, 1]) exceeds
#: this many times the texel's spread ...
SPREAD_FACTOR = 4.0
#: ... and at least this distance (about 28 levels of 255): lighting, make-up and tracking error stay below.
MIN_DISTANCE = 0.11
#: A blob is an occluder only if its median colour distance reaches this (an occluder differs throughout,
#: the actor's own variation, a shadow or the teeth in a wide smile, only at its edges).
BLOB_DISTANCE = 0.25
#: Blobs smaller than this share of the tracked mouth region are specks, not occluders.
MIN_BLOB_SHARE = 0.01
#: The kept region reaches this far (pixels) beyond the occluder's hull: its soft edge and motion blur.
MARGIN_PX = 3
#: Pixels within this reach (pixels) of an occluder that the test cannot judge (the mouth opening, beyond
#: the mouth region) are kept with it: where the hull's straight edge crosses the opening, the occluder may bulge.
UNJUDGED_REACH_PX = 4
#: Sampled frames whose mouth region differs this much are left out when the look is learned again.
RELEARN_SHARE = 0.03


@dataclass(frozen=True)
class MouthLook:
    """The actor's own mouth region in texture space, learned from the shot.

    Attributes
    ----------
    box : (x0, y0, x1, y1)
        The texel box of the mouth region.
    median : ndarray, shape (bh, bw, 3), float32
        Each texel's usual colour, RGB in [0, 1].
    spread : ndarray, shape (bh, bw), float32
        Each texel's robust spread of colour distance (1.4826 x the median
        distance from ``median``).
    known : ndarray, shape (bh, bw), bool
        Texels seen in enough frames to be judged.
    frames : int
        Frames the look was learned from.
    """

    box: tuple[int, int, int, int]
    median: np.ndarray
    spread: np.ndarray
    known: np.ndarray
    frames: int


def _stats(stack: np.ndarray, seen: np.ndarray, *, min_frames: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    data = np.where(seen[..., None], stack, np.nan)
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)   # texels never seen are NaN on purpose
        med = np.nanmedian(data, axis=0)
        dist = np.linalg.norm(data - med[None], axis=-1)
        spread = 1.4826 * np.nanmedian(dist, axis=0)
    known = (seen.sum(axis=0) >= min_frames) & np.isfinite(spread) & np.all(np.isfinite(med), axis=-1)
    return (np.nan_to_num(med).astype(np.float32), np.nan_to_num(spread).astype(np.float32), known)


def learn_mouth_look(samples: Iterable[tuple[np.ndarray, np.ndarray]], box: tuple[int, int, int, int], *,
                     min_frames: int = 5) -> MouthLook:
    """Learn the mouth region's usual look from unwrapped frames.

    Parameters
    ----------
    samples : iterable of (texture, valid)
        Per sampled frame, its unwrap into the texel ``box``
        (:func:`~vdub_studio.render.texture.unwrap` with ``box``): colours in
        [0, 1], shape (bh, bw, 3), and the texels seen, shape (bh, bw).
    box : (x0, y0, x1, y1)
        The texel box of the samples.
    min_frames : int
        Texels seen in fewer frames are not judged.

    Returns
    -------
    MouthLook
        Learned twice: the second time without the frames where more than
        :data:`RELEARN_SHARE` of the region was outside the first look.

    Raises
    ------
    ValueError
        If no sample is given or the samples do not have the box's shape.
    """
    tex, seen = [], []
    x0, y0, x1, y1 = box
    for t, v in samples:
        t = np.asarray(t, np.float32)[..., :3]
        if t.shape[:2] != (y1 - y0, x1 - x0):
            raise ValueError(f"a sample is {t.shape[:2]}, the box is {(y1 - y0, x1 - x0)}")
        tex.append(t)
        seen.append(np.asarray(v, bool))
    if not tex:
        raise ValueError("learn_mouth_look needs at least one sampled frame")
    stack, ok = np.stack(tex), np.stack(seen)
    med, spread, known = _stats(stack, ok, min_frames=min(min_frames, len(tex)))
    dist = np.linalg.norm(stack - med[None], axis=-1)
    off = ok & known[None] & (dist > np.maximum(SPREAD_FACTOR * spread, MIN_DISTANCE)[None])
    share = off.sum(axis=(1, 2)) / np.maximum((ok & known[None]).sum(axis=(1, 2)), 1)
    clean = share <= RELEARN_SHARE
    if clean.sum() >= min(min_frames, len(tex)) and not clean.all():
        med, spread, known = _stats(stack[clean], ok[clean], min_frames=min(min_frames, int(clean.sum())))
    return MouthLook(box=tuple(int(b) for b in box), median=med, spread=spread, known=known,
                     frames=int(clean.sum()) if clean.sum() >= min(min_frames, len(tex)) else len(tex))


#: Colour bins per channel of the actor's palette (:func:`_palette`), and how far (bins) a colour may lie.
PALETTE_BINS, PALETTE_REACH = 32, 2
#: A blob whose pixels are mostly colours of the actor's own mouth region is the actor's (not an occluder).
OWN_COLOURS_SHARE = 0.5


def _palette(look: MouthLook) -> np.ndarray:
    """Which colours the actor's mouth region shows anywhere: a (bins, bins, bins) bool grid, grown by the reach."""
    from scipy.ndimage import binary_dilation

    grid = np.zeros((PALETTE_BINS,) * 3, bool)
    c = np.clip((look.median[look.known] * PALETTE_BINS).astype(int), 0, PALETTE_BINS - 1)
    grid[c[:, 0], c[:, 1], c[:, 2]] = True
    return binary_dilation(grid, np.ones((2 * PALETTE_REACH + 1,) * 3, bool))


def _in_palette(palette: np.ndarray, colours: np.ndarray) -> np.ndarray:
    c = np.clip((np.asarray(colours) * PALETTE_BINS).astype(int), 0, PALETTE_BINS - 1)
    return palette[c[:, 0], c[:, 1], c[:, 2]]


@dataclass(frozen=True)
class Occluder:
    """What :func:`find_occluder` saw in one frame.

    Attributes
    ----------
    roi : (x0, y0, x1, y1)
        Pixel box of ``mask`` in the frame.
    mask : ndarray, shape (y1 - y0, x1 - x0), bool
        Pixels to keep original (the occluders' hulls and margin).
    share : float
        Share of the judged mouth region covered by what differs (0 when nothing does).
    """

    roi: tuple[int, int, int, int]
    mask: np.ndarray
    share: float

    def full(self, shape: tuple[int, int]) -> np.ndarray:
        """``mask`` in a whole frame of ``shape`` (h, w)."""
        out = np.zeros(shape, bool)
        x0, y0, x1, y1 = self.roi
        out[y0:y1, x0:x1] = self.mask
        return out


def find_occluder(rgb, vertices_px: np.ndarray, texel_coords: np.ndarray, triangles: np.ndarray,
                  look: MouthLook, *, frame_size: tuple[int, int] | None = None) -> Occluder:
    """Find what covers the mouth region in one frame (see the module docstring).

    Parameters
    ----------
    rgb : ndarray, shape (h, w, 3), uint8, or callable
        The frame, or ``read((x0, y0, x1, y1)) -> (y1 - y0, x1 - x0, 3) uint8`` of
        it with ``frame_size`` (the renderer's injected source: only the mouth's box is read).
    vertices_px : ndarray, shape (v, >=2)
        The tracked mesh in this frame's pixels (depth in column 2 when given).
    texel_coords : ndarray, shape (v, 2)
        The mesh's texel positions (:attr:`TextureSpace.texel_coords`).
    triangles : ndarray, shape (t, 3)
        The mouth region's triangles (the ones the look was learned on).
    look : MouthLook
    frame_size : (h, w), optional
        The frame's size, with a ``read`` callable.

    Returns
    -------
    Occluder
        An empty mask (share 0) when nothing differs or the region is not in the frame.
    """
    if callable(rgb):
        read = rgb
        h, w = (int(v) for v in frame_size)
    else:
        img = np.asarray(rgb)
        h, w = img.shape[:2]

        def read(box):
            return img[box[1]:box[3], box[0]:box[2]]
    v = np.asarray(vertices_px, np.float64)
    tris = np.asarray(triangles)
    used = np.unique(tris)
    pts = v[used, :2]
    empty = Occluder((0, 0, 0, 0), np.zeros((0, 0), bool), 0.0)
    if not np.all(np.isfinite(pts)):
        return empty
    pad = 2 * MARGIN_PX + 2
    x0, y0 = max(int(np.floor(pts[:, 0].min())) - pad, 0), max(int(np.floor(pts[:, 1].min())) - pad, 0)
    x1, y1 = min(int(np.ceil(pts[:, 0].max())) + pad + 1, w), min(int(np.ceil(pts[:, 1].max())) + pad + 1, h)
    if x1 <= x0 or y1 <= y0:
        return empty
    vc = np.zeros((len(v), 3))
    vc[:, :2] = v[:, :2] - (x0, y0)
    if v.shape[1] > 2:
        vc[:, 2] = v[:, 2]
    bx0, by0, _, _ = look.box
    r = rasterise(vc, tris, width=x1 - x0, height=y1 - y0,
                  attributes=np.asarray(texel_coords, np.float32) - np.float32([bx0, by0]))
    if not r.mask.any():
        return empty
    mx = np.where(r.mask, r.attributes[..., 0], -1e4).astype(np.float32)
    my = np.where(r.mask, r.attributes[..., 1], -1e4).astype(np.float32)
    expect = cv2.remap(look.median, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    spread = cv2.remap(look.spread, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    known = cv2.remap(look.known.astype(np.float32), mx, my, cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT,
                      borderValue=0) > 0.5
    known &= r.mask
    if not known.any():
        return empty
    crop = np.asarray(read((x0, y0, x1, y1)))[..., :3].astype(np.float32) / 255.0
    # the light of this frame: a per-channel gain on the region's median colour
    gain = np.median(crop[known], axis=0) / np.maximum(np.median(expect[known], axis=0), 1e-3)
    dist = np.linalg.norm(crop - expect * gain, axis=-1)
    off = known & (dist > np.maximum(SPREAD_FACTOR * spread, MIN_DISTANCE))
    off = cv2.morphologyEx(off.astype(np.uint8), cv2.MORPH_OPEN, np.ones((3, 3), np.uint8)).astype(bool)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(off.astype(np.uint8), connectivity=8)
    min_area = MIN_BLOB_SHARE * known.sum()
    keep = np.zeros(off.shape, np.uint8)
    covered = 0
    own = None
    for k in range(1, n):
        if stats[k, cv2.CC_STAT_AREA] < min_area:
            continue
        blob = labels == k
        if np.median(dist[blob]) < BLOB_DISTANCE:   # the actor's own variation (a shadow, the teeth)
            continue
        if own is None:
            own = _palette(look)
        if _in_palette(own, crop[blob] / np.maximum(gain, 1e-3)).mean() >= OWN_COLOURS_SHARE:
            continue   # the actor's own colours moved (lips rolled in show skin): not something in front
        covered += int(stats[k, cv2.CC_STAT_AREA])
        # the hull of its clearly different pixels: its fringe of marginal ones (where the
        # occluder touches a wide-open mouth, say) would stretch the hull over the actor's own mouth
        ys, xs = np.nonzero((labels == k) & (dist >= BLOB_DISTANCE))
        hull = cv2.convexHull(np.stack([xs, ys], axis=1).astype(np.int32))
        cv2.fillConvexPoly(keep, hull, 1)
    if not covered:
        return Occluder((x0, y0, x1, y1), np.zeros((y1 - y0, x1 - x0), bool), 0.0)
    # pixels not judged the actor's own (the mouth opening, beyond the region) next to the hull are taken too
    reach = 2 * UNJUDGED_REACH_PX + 1
    near = cv2.dilate(keep, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (reach, reach))).astype(bool)
    keep = (keep.astype(bool) | (near & ~(known & ~off))).astype(np.uint8)
    size = 2 * MARGIN_PX + 1
    keep = cv2.dilate(keep, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size)))
    return Occluder((x0, y0, x1, y1), keep.astype(bool), float(covered / known.sum()))


def keep_original(composite: np.ndarray, original: np.ndarray, occluder: Occluder | None) -> np.ndarray:
    """The composite with the occluder's pixels put back exactly as in ``original`` (a new array when changed).

    Examples
    --------
    >>> a, b = np.zeros((4, 4, 3), np.uint8), np.full((4, 4, 3), 9, np.uint8)
    >>> occ = Occluder((1, 1, 3, 3), np.ones((2, 2), bool), 0.25)
    >>> int(keep_original(a, b, occ)[..., 0].sum())
    36
    """
    if occluder is None or not occluder.mask.any():
        return composite
    out = np.array(composite, copy=True)
    x0, y0, x1, y1 = occluder.roi
    m = occluder.mask
    out[y0:y1, x0:x1][m] = np.asarray(original)[y0:y1, x0:x1][m]
    return out
