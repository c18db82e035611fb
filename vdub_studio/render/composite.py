"""Feathered compositing of the rendered mouth into the original frame.

The guarantee of this module: every pixel outside the *change region* (the
support of the blend mask plus the support of the jaw warp) of the frame that
:func:`composite` returns is bit-identical to the original decoded frame. It
holds by construction: the output starts as a copy of the original, and only
pixels inside the region are ever written.

Images are 8-bit (``uint8``, blended by OpenCV in one rounding pass) or, for a
source deeper than 8 bits, ``uint16`` (full 16-bit scale) or ``float32`` in
[0, 1]: those are blended in float and rounded once to their own depth, so a
10-bit source's mouth is never quantised to 8 bits (docs/architecture.md,
"Picture path").
"""

from __future__ import annotations

import cv2
import numpy as np

__all__ = ["feather_mask", "change_region", "composite", "masked_copy", "COLOR_MATCH_MODES", "mix_strength",
           "IMAGE_DTYPES", "to_unit", "from_unit", "to_u8"]

#: Pixel types an image to composite may have: 8-bit, 16-bit (full scale), float in [0, 1].
IMAGE_DTYPES = (np.dtype(np.uint8), np.dtype(np.uint16), np.dtype(np.float32))
_SCALE = {np.dtype(np.uint8): 255.0, np.dtype(np.uint16): 65535.0}


def to_unit(img: np.ndarray) -> np.ndarray:
    """An image of :data:`IMAGE_DTYPES` as float32 in [0, 1] (float32 is returned as it is).

    Examples
    --------
    >>> import numpy as np
    >>> to_unit(np.array([0, 255], np.uint8)).tolist(), to_unit(np.array([65535], np.uint16)).tolist()
    ([0.0, 1.0], [1.0])
    """
    a = np.asarray(img)
    scale = _SCALE.get(a.dtype)
    if scale is None:
        return a.astype(np.float32, copy=False)
    return a.astype(np.float32) * np.float32(1.0 / scale)


def from_unit(img: np.ndarray, dtype) -> np.ndarray:
    """Float [0, 1] ``img`` rounded once to ``dtype`` (:data:`IMAGE_DTYPES`; float32 is clipped only).

    Examples
    --------
    >>> import numpy as np
    >>> from_unit(np.array([0.5, 2.0], np.float32), np.uint16).tolist()
    [32768, 65535]
    """
    dt = np.dtype(dtype)
    a = np.clip(np.asarray(img, np.float32), 0.0, 1.0)
    scale = _SCALE.get(dt)
    if scale is None:
        return a.astype(dt, copy=False)
    return np.rint(a * np.float32(scale)).astype(dt)


def to_u8(img: np.ndarray) -> np.ndarray:
    """An image of :data:`IMAGE_DTYPES` rounded to 8 bits (``uint8`` is returned as it is).

    Examples
    --------
    >>> import numpy as np
    >>> to_u8(np.array([257 * 200 + 128], np.uint16)).tolist()
    [200]
    """
    a = np.asarray(img)
    if a.dtype == np.uint8:
        return a
    if a.dtype == np.uint16:
        return ((a.astype(np.uint32) * 255 + 32767) // 65535).astype(np.uint8)
    return from_unit(a, np.uint8)


def mix_strength(t: int, fps: float, strength: float, mixes, ramp_frames: int) -> float:
    """Mix of the synthesised mouth at frame ``t``: the global ``strength`` times that of each mix event.

    A mix event (``start``, ``end`` in seconds, ``strength``) weighs the
    synthesised mouth by its strength inside the interval and ramps back
    linearly over ``ramp_frames`` frames outside it. A frame is judged at
    its centre: frame 23 at 25 fps is at 0.94 s, 1.5 frames before an event
    starting at 1 s, so a 4-frame ramp keeps 1.5 / 4 of the synthesis there.

    Examples
    --------
    >>> from types import SimpleNamespace as E
    >>> ev = [E(start=1.0, end=2.0, strength=0.0)]
    >>> [round(mix_strength(t, 25.0, 1.0, ev, 4), 3) for t in (30, 23, 60)]
    [0.0, 0.375, 1.0]
    """
    s = float(strength)
    ramp = max(int(ramp_frames), 1)
    centre = (t + 0.5) / float(fps)
    for e in mixes:
        if e.start <= centre < e.end:
            d = 0.0
        else:
            d = min(abs(centre - e.start), abs(centre - e.end)) * float(fps)
        if d < ramp:
            w = 1.0 - d / ramp if d > 0 else 1.0
            s *= 1.0 - w * (1.0 - float(e.strength))
    return float(np.clip(s, 0.0, 1.0))

#: Accepted values of ``composite(color_match=...)``.
COLOR_MATCH_MODES = (None, "mean_std", "poisson")


def masked_copy(dst: np.ndarray, src: np.ndarray, mask: np.ndarray) -> None:
    """``dst[mask] = src[mask]`` in place, for images of the same shape and dtype.

    The same as ``np.copyto(dst, src, where=mask[..., None])``, some fifty
    times faster on frame-sized crops (``cv2.copyTo``); ``dst`` may be a view
    (a box of a larger frame).

    Examples
    --------
    >>> import numpy as np
    >>> d = np.zeros((2, 3, 3), np.uint8); m = np.zeros((2, 3), bool); m[1, 2] = True
    >>> masked_copy(d, np.full((2, 3, 3), 7, np.uint8), m)
    >>> d[..., 0].tolist()
    [[0, 0, 0], [0, 0, 7]]
    """
    m = np.asarray(mask, dtype=bool)
    if dst.shape != src.shape or dst.dtype != src.dtype or m.shape != dst.shape[:2]:
        raise ValueError(f"masked_copy needs equal images and an (h, w) mask, got {dst.shape} {dst.dtype}, "
                         f"{src.shape} {src.dtype} and {m.shape}")
    if dst.ndim == 3 and dst.shape[2] <= 4 and dst.dtype in (np.uint8, np.float32) and dst.strides[-1] == dst.itemsize:
        res = cv2.copyTo(np.ascontiguousarray(src), m.view(np.uint8), dst)
        if np.shares_memory(res, dst):
            return
    np.copyto(dst, src, where=m[..., None] if dst.ndim == 3 else m)


def _box(mask: np.ndarray, margin: int = 0) -> tuple[int, int, int, int] | None:
    """Half-open ``(x0, y0, x1, y1)`` of a boolean mask, grown by ``margin``, or None."""
    rows = np.flatnonzero(mask.any(axis=1))
    if not rows.size:
        return None
    cols = np.flatnonzero(mask[rows[0]:rows[-1] + 1].any(axis=0))
    h, w = mask.shape
    return (max(int(cols[0]) - margin, 0), max(int(rows[0]) - margin, 0),
            min(int(cols[-1]) + 1 + margin, w), min(int(rows[-1]) + 1 + margin, h))


def feather_mask(mask: np.ndarray, *, radius_px: float) -> np.ndarray:
    """Soft blend weights that fall from 1 inside a mask to 0 at its edge.

    The ramp runs *inwards* (a smoothstep of the distance to the mask's
    outside), so the weights are non-zero only inside ``mask``.

    Parameters
    ----------
    mask : ndarray, shape (h, w), bool
        The projected mouth region.
    radius_px : float
        Width of the ramp in pixels (0: a hard mask).

    Returns
    -------
    ndarray, shape (h, w), float32 in [0, 1]

    Examples
    --------
    >>> import numpy as np
    >>> m = np.zeros((9, 9), bool); m[1:8, 1:8] = True
    >>> a = feather_mask(m, radius_px=3)
    >>> float(a[4, 4]), float(a[1, 4]) < 0.5, float(a[0, 4])
    (1.0, True, 0.0)
    """
    m = np.asarray(mask, dtype=bool)
    if m.ndim != 2:
        raise ValueError(f"mask must be a 2-D boolean image, got shape {m.shape}")
    if not radius_px >= 0:
        raise ValueError(f"radius_px must be non-negative, got {radius_px}")
    out = np.zeros(m.shape, dtype=np.float32)
    box = _box(m, margin=1)
    if box is None:
        return out
    x0, y0, x1, y1 = box
    sub = np.pad(m[y0:y1, x0:x1], 1).astype(np.uint8)  # outside the frame counts as outside
    if radius_px == 0:
        out[y0:y1, x0:x1] = sub[1:-1, 1:-1]
        return out
    d = cv2.distanceTransform(sub, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)[1:-1, 1:-1]
    # t * t * (3 - 2 t) of t = clip(d / r, 0, 1), in place (the same float32 operations in the same order)
    t = np.divide(d, np.float32(radius_px))
    np.clip(t, 0.0, 1.0, out=t)
    ramp = np.multiply(t, np.float32(-2.0))
    ramp += np.float32(3.0)
    np.multiply(t, t, out=t)
    np.multiply(t, ramp, out=out[y0:y1, x0:x1])
    return out


def change_region(mask_soft: np.ndarray, warp_support: np.ndarray | None = None) -> np.ndarray:
    """The pixels a composite may change: blend support plus jaw-warp support.

    Parameters
    ----------
    mask_soft : ndarray, shape (h, w), float
    warp_support : ndarray, shape (h, w), bool, optional

    Returns
    -------
    ndarray, shape (h, w), bool
    """
    region = np.asarray(mask_soft) > 0
    if warp_support is not None:
        ws = np.asarray(warp_support, dtype=bool)
        if ws.shape != region.shape:
            raise ValueError(f"warp_support is {ws.shape}, mask_soft is {region.shape}")
        region = region | ws
    return region


def _as_float(img: np.ndarray) -> np.ndarray:
    """uint8 -> [0, 1] float32; float stays (expected in [0, 1])."""
    if img.dtype == np.uint8:
        return img.astype(np.float32) * (1.0 / 255.0)
    return img.astype(np.float32, copy=False)


def _match_mean_std(rendered: np.ndarray, base: np.ndarray, ring: np.ndarray) -> np.ndarray:
    if ring.sum() < 8:
        return rendered
    r, b = rendered[ring], base[ring]
    mr, sr = r.mean(axis=0), r.std(axis=0)
    mb, sb = b.mean(axis=0), b.std(axis=0)
    gain = np.where(sr > 1e-6, sb / np.maximum(sr, 1e-6), 1.0)
    gain = np.clip(gain, 0.5, 2.0)
    return (rendered - mr) * gain + mb


def composite(
    original_frame: np.ndarray,
    rendered_face: np.ndarray,
    mask_soft: np.ndarray,
    *,
    change_region: np.ndarray,
    background: np.ndarray | None = None,
    strength: float = 1.0,
    color_match: str | None = None,
) -> np.ndarray:
    """Blend the rendered face into the frame, touching only ``change_region``.

    Parameters
    ----------
    original_frame : ndarray, shape (h, w, 3), uint8, uint16 or float32
        The decoded frame (:data:`IMAGE_DTYPES`). Never modified.
    rendered_face : ndarray, shape (h, w, 3), float in [0, 1] or uint8
        The rendered mouth (only its values where ``mask_soft > 0`` matter).
    mask_soft : ndarray, shape (h, w), float in [0, 1]
        Blend weight of the rendered face (see :func:`feather_mask`).
    change_region : ndarray, shape (h, w), bool
        Pixels that may change (see :func:`change_region`). Weights outside it
        are ignored.
    background : ndarray, shape (h, w, 3), optional
        What the face is drawn over inside the region (the jaw-warped frame), of
        the frame's type; the original frame when omitted.
    strength : float in [0, 1], default 1
        Interpolation between the original mouth (0) and the synthesised one (1).
    color_match : {None, "mean_std", "poisson"}, default None
        Match the rendered face's colours to the background at the seam: by the
        mean and standard deviation over the feather band, or by Poisson
        blending (``cv2.seamlessClone``) inside the mask.

    Returns
    -------
    ndarray, shape (h, w, 3), of the frame's type
        Equal to ``original_frame``, bit for bit, outside ``change_region``.
        A deep frame (uint16, float32) is blended in float and rounded once.
    """
    orig = np.asarray(original_frame)
    if orig.dtype not in IMAGE_DTYPES or orig.ndim != 3:
        raise ValueError(f"original_frame must be an (h, w, c) uint8, uint16 or float32 image, got {orig.dtype} "
                         f"{orig.shape}")
    h, w = orig.shape[:2]
    rend = np.asarray(rendered_face)
    alpha = np.asarray(mask_soft, dtype=np.float32)
    region = np.asarray(change_region, dtype=bool)
    for name, arr, shape in (("rendered_face", rend, orig.shape), ("mask_soft", alpha, (h, w)),
                             ("change_region", region, (h, w))):
        if arr.shape != shape:
            raise ValueError(f"{name} has shape {arr.shape}, expected {shape}")
    base = orig if background is None else np.asarray(background)
    if base.shape != orig.shape or base.dtype != orig.dtype:
        raise ValueError(f"background must be a {orig.dtype} image of shape {orig.shape}, got {base.dtype} "
                         f"{base.shape}")
    if not 0.0 <= float(strength) <= 1.0:
        raise ValueError(f"strength must be within [0, 1], got {strength}")
    if color_match not in COLOR_MATCH_MODES:
        raise ValueError(f"color_match must be one of {COLOR_MATCH_MODES}, got {color_match!r}")

    out = orig.copy()
    box = _box(region)
    if box is None:
        return out
    x0, y0, x1, y1 = box
    s = np.s_[y0:y1, x0:x1]
    reg = region[s]
    # inside the region the background shows (the warped frame) ...
    masked_copy(out[s], base[s], reg)
    a_full = np.clip(alpha[s], 0.0, 1.0) * float(strength) * reg
    abox = _box(a_full > 0)
    if abox is None:
        return out
    # ... and the face is blended over it where its weight is positive
    ax0, ay0, ax1, ay1 = abox
    sa = np.s_[y0 + ay0:y0 + ay1, x0 + ax0:x0 + ax1]
    a = np.ascontiguousarray(a_full[ay0:ay1, ax0:ax1], dtype=np.float32)
    if orig.dtype != np.uint8:
        masked_copy(out[sa], _blend_deep(rend[sa], base[sa], a, color_match), a > 0)
        return out
    b8 = np.ascontiguousarray(base[sa])
    if color_match is None:
        r8 = rend[sa] if rend.dtype == np.uint8 else cv2.convertScaleAbs(np.asarray(rend[sa], np.float32), alpha=255.0)
    else:
        b = b8.astype(np.float32) * (1.0 / 255.0)
        r = _as_float(rend[sa])
        r = _match_mean_std(r, b, (a > 0) & (a < 1)) if color_match == "mean_std" else _poisson(r, b8, a > 0)
        r8 = cv2.convertScaleAbs(np.clip(r, 0.0, 1.0).astype(np.float32), alpha=255.0)
    # (a r + (1 - a) b), rounded, in one pass
    patch = cv2.blendLinear(np.ascontiguousarray(r8), b8, a, 1.0 - a)
    masked_copy(out[sa], patch, a > 0)
    return out


def _blend_deep(rend: np.ndarray, base: np.ndarray, a: np.ndarray, color_match: str | None) -> np.ndarray:
    """``a r + (1 - a) b`` in float for a deep box, rounded once to the base's type (no 8-bit step)."""
    b = to_unit(base)
    r = np.clip(to_unit(rend), 0.0, 1.0)
    if color_match == "mean_std":
        r = _match_mean_std(r, b, (a > 0) & (a < 1))
    elif color_match == "poisson":  # OpenCV's seamless clone is 8-bit: only the face's colours pass through it
        r = _poisson(r, to_u8(b), a > 0)
    aa = a[..., None]
    return from_unit(r * aa + b * (np.float32(1.0) - aa), base.dtype)


def _poisson(rendered: np.ndarray, base_u8: np.ndarray, support: np.ndarray) -> np.ndarray:
    """Poisson-blend the rendered patch into the base inside ``support``."""
    sub = support.astype(np.uint8) * 255
    # seamlessClone needs the mask away from the patch border
    sub[0, :] = sub[-1, :] = 0
    sub[:, 0] = sub[:, -1] = 0
    if sub.sum() == 0:
        return rendered
    src = np.clip(np.rint(rendered * 255.0), 0, 255).astype(np.uint8)
    x, y, bw, bh = cv2.boundingRect(sub)
    centre = (x + bw // 2, y + bh // 2)
    try:
        cloned = cv2.seamlessClone(src, np.ascontiguousarray(base_u8), sub, centre, cv2.NORMAL_CLONE)
    except cv2.error:
        return rendered
    return cloned.astype(np.float32) * (1.0 / 255.0)
