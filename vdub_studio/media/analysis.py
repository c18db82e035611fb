"""Small RGB pictures for analysis, taken from a decoded frame without converting all of it.

Face tracking looks at a square around each face and, now and then, at the
whole frame shrunk to a few hundred pixels; cut detection looks at the whole
frame shrunk. Neither needs the full-size RGB frame, whose conversion costs in
proportion to the frame (at 2160p more than the tracker itself). The functions
here accept either a packed RGB ``uint8`` array or a decoded
``av.VideoFrame`` in its own pixel format: from a planar YUV frame they cut the
wanted samples out of the planes first (:mod:`vdub_studio.media.planes`),
shrink them plane by plane by a power of two while that keeps the picture at
least as large as asked (an exact box average with OpenCV, several times
cheaper than swscale's area filter), and let swscale scale the rest and
convert, in the frame's own matrix and range. The cost is bounded by the
output and the box, not by the frame.

When the output is the box shrunk by a power of two on both axes
(:func:`halving_steps`; the region tracker chooses its squares so), no swscale
pass is needed at all: each plane is halved by OpenCV's exact 2 x 2 average
until luma and chroma both reach the output size, and the small planes are
converted to RGB by one affine transform in the frame's matrix and range
(:func:`yuv_matrix`). That costs about a quarter of the swscale path at 2160p
(docs/benchmarks.md, "Tracking on a region around the face"); it agrees with
the converted-then-averaged picture to rounding.
"""

from __future__ import annotations

import av
import numpy as np

from vdub_studio.media.planes import _colour_args, _copy_props, _sub, aligned_box, chroma_shift, plane_arrays, \
    read_box, supports

__all__ = ["as_rgb", "box_reader", "frame_size", "halved", "halving_steps", "resized", "square_crop", "shrunk",
           "yuv_matrix"]


def frame_size(frame: np.ndarray | av.VideoFrame) -> tuple[int, int]:
    """``(width, height)`` of an RGB array or a decoded frame."""
    if isinstance(frame, av.VideoFrame):
        return int(frame.width), int(frame.height)
    return int(frame.shape[1]), int(frame.shape[0])


def _to_rgb8(frame: av.VideoFrame, width: int, height: int) -> np.ndarray:
    """``frame`` scaled to ``width`` x ``height`` (area filter) as packed RGB ``uint8``."""
    args = _colour_args(frame) if supports(frame.format.name) else {}
    if frame.format.components[0].bits > 8:
        # as media.decode.frame_to_rgb: swscale's direct path to rgb24 is biased at high bit depth
        wide = frame.reformat(width=width, height=height, format="rgb48le", interpolation="AREA", **args)
        arr = ((wide.to_ndarray().astype(np.uint32) * 255 + 32767) // 65535).astype(np.uint8)
    else:
        arr = frame.reformat(width=width, height=height, format="rgb24", interpolation="AREA",
                             **args).to_ndarray()
    return np.ascontiguousarray(arr)


def _reduced(frame: av.VideoFrame, box: tuple[int, int, int, int], out_side: int) -> av.VideoFrame | None:
    """``box`` of a planar frame shrunk plane by plane by the largest power of two that keeps it at least
    ``out_side`` wide (an exact box average, much cheaper than swscale's area filter over the whole box),
    or None when no such factor divides every plane's box."""
    import cv2

    x0, y0, x1, y1 = box
    w, h = x1 - x0, y1 - y0
    k = 1
    while w // (2 * k) >= out_side and h // (2 * k) >= out_side and k < 16:
        k *= 2
    sx, sy = chroma_shift(frame.format.name)
    if k == 1 or w % (k << sx) or h % (k << sy) or x0 % (1 << sx) or y0 % (1 << sy):
        return None
    small = av.VideoFrame(w // k, h // k, frame.format.name)
    src = plane_arrays(frame)
    for i, dst in enumerate(plane_arrays(small)):
        ax, ay = (sx, sy) if i in (1, 2) else (0, 0)
        part = src[i][y0 >> ay:y1 >> ay, x0 >> ax:x1 >> ax]
        dst[...] = cv2.resize(part, (dst.shape[1], dst.shape[0]), interpolation=cv2.INTER_AREA)
    _copy_props(frame, small)
    return small


#: Luma/chroma weights (Kr, Kb) of the YUV matrices, by FFmpeg's colour space number (unspecified and
#: others: BT.601, swscale's default).
_MATRICES = {1: (0.2126, 0.0722), 4: (0.30, 0.11), 5: (0.299, 0.114), 6: (0.299, 0.114), 7: (0.212, 0.087),
             9: (0.2627, 0.0593), 10: (0.2627, 0.0593)}


def yuv_matrix(colorspace: int, full_range: bool, bits: int = 8) -> np.ndarray:
    """The 3 x 4 affine map from ``(Y, Cb, Cr, 1)`` samples of ``bits`` bits to 8-bit ``(R, G, B)``.

    Parameters
    ----------
    colorspace : int
        FFmpeg's colour space number (1: BT.709, 9/10: BT.2020, 5/6: BT.601, ...); unspecified
        and unknown ones are read as BT.601, as swscale does.
    full_range : bool
        Full ("JPEG") range samples; otherwise limited (16-235 / 16-240 at 8 bits).
    bits : int
        Sample depth.

    Examples
    --------
    >>> m = yuv_matrix(1, False)
    >>> np.round(m @ np.array([235.0, 128.0, 128.0, 1.0]), 3).tolist()
    [255.0, 255.0, 255.0]
    """
    kr, kb = _MATRICES.get(int(colorspace), (0.299, 0.114))
    kg = 1.0 - kr - kb
    top = float((1 << bits) - 1)
    if full_range:
        ys, cs, y0 = 255.0 / top, 255.0 / top, 0.0
    else:
        unit = float(1 << (bits - 8))
        ys, cs, y0 = 255.0 / (219.0 * unit), 255.0 / (224.0 * unit), 16.0 * unit
    c0 = float(1 << (bits - 1))
    rows = np.array([[1.0, 0.0, 2 * (1 - kr)],
                     [1.0, -2 * (1 - kb) * kb / kg, -2 * (1 - kr) * kr / kg],
                     [1.0, 2 * (1 - kb), 0.0]])
    m = np.zeros((3, 4))
    m[:, 0] = rows[:, 0] * ys
    m[:, 1:3] = rows[:, 1:3] * cs
    m[:, 3] = -m[:, 0] * y0 - (m[:, 1] + m[:, 2]) * c0
    return m


def halving_steps(width: int, height: int, out_width: int, out_height: int) -> int:
    """``j`` with ``(width, height) == (out_width << j, out_height << j)``, or -1 when the sizes are not so related.

    Examples
    --------
    >>> halving_steps(1536, 1536, 384, 384), halving_steps(1540, 1540, 385, 385), halving_steps(100, 100, 60, 60)
    (2, 2, -1)
    """
    for j in range(0, 8):
        if (out_width << j, out_height << j) == (width, height):
            return j
    return -1


def _halve(plane: np.ndarray, times_x: int, times_y: int) -> np.ndarray:
    """``plane`` averaged over 2 x 2 blocks (OpenCV's exact area path) ``min`` times, then along one axis."""
    import cv2

    while times_x > 0 and times_y > 0:
        h, w = plane.shape
        plane = cv2.resize(plane, (w // 2, h // 2), interpolation=cv2.INTER_AREA)
        times_x, times_y = times_x - 1, times_y - 1
    wide = plane.dtype.type
    while times_x > 0:
        plane = ((plane[:, 0::2].astype(np.uint32) + plane[:, 1::2] + 1) >> 1).astype(wide)
        times_x -= 1
    while times_y > 0:
        plane = ((plane[0::2].astype(np.uint32) + plane[1::2] + 1) >> 1).astype(wide)
        times_y -= 1
    return plane


def _halved_rgb(frame: av.VideoFrame, box: tuple[int, int, int, int], steps: int) -> np.ndarray | None:
    """``box`` of a planar frame shrunk by ``2 ** steps`` on both axes, as RGB ``uint8`` with no swscale pass;
    None when the box does not split into whole chroma samples at that size (the caller scales otherwise)."""
    import cv2

    name = frame.format.name
    sx, sy = chroma_shift(name)
    x0, y0, x1, y1 = box
    w, h = x1 - x0, y1 - y0
    if steps < max(sx, sy) or w % (1 << steps) or h % (1 << steps) or x0 % (1 << sx) or y0 % (1 << sy):
        return None
    planes = plane_arrays(frame)
    bits = frame.format.components[0].bits
    small = [_halve(planes[0][y0:y1, x0:x1], steps, steps)]
    for i in (1, 2):
        part = planes[i][y0 >> sy:y1 >> sy, x0 >> sx:x1 >> sx]
        small.append(_halve(part, steps - sx, steps - sy))
    full = frame.color_range == 2 or name.startswith("yuvj")
    m = yuv_matrix(frame.colorspace, full, bits)
    if bits > 8:   # the transform keeps the sample type: map straight to 8-bit values, then narrow
        rgb = cv2.transform(cv2.merge([p.astype(np.float32) for p in small]), m.astype(np.float32))
        return np.clip(rgb + 0.5, 0, 255).astype(np.uint8)
    return cv2.transform(cv2.merge(small), m)


def halved(frame: np.ndarray | av.VideoFrame, max_side: int) -> tuple[np.ndarray, float]:
    """The whole frame shrunk by the smallest power of two that brings its longer side to at most ``max_side``.

    A decoded planar frame whose size splits so is shrunk plane by plane with no
    swscale pass (see the module docstring); other frames as :func:`shrunk`.

    Returns
    -------
    rgb : ndarray, shape (h', w', 3), uint8
    scale : float
        ``w' / w``: a point at ``p`` in ``rgb`` lies at ``p / scale`` in the frame.
    """
    w, h = frame_size(frame)
    j = 0
    while max(w, h) >> j > max_side:
        j += 1
    if j and isinstance(frame, av.VideoFrame) and supports(frame.format.name) and not (w % (1 << j) or h % (1 << j)):
        rgb = _halved_rgb(frame, (0, 0, w, h), j)
        if rgb is not None:
            return rgb, 1.0 / (1 << j)
    return shrunk(frame, max_side)


def _scaled(frame: av.VideoFrame, box: tuple[int, int, int, int], width: int, height: int) -> np.ndarray:
    """``box`` (aligned) of a planar frame scaled to ``width`` x ``height`` RGB ``uint8``."""
    small = _reduced(frame, box, max(width, height))
    return _to_rgb8(small if small is not None else _sub(frame, box), width, height)


def _resize(rgb: np.ndarray, width: int, height: int) -> np.ndarray:
    import cv2

    if rgb.shape[1] == width and rgb.shape[0] == height:
        return np.ascontiguousarray(rgb)
    return cv2.resize(rgb, (width, height), interpolation=cv2.INTER_AREA)


def resized(frame: np.ndarray | av.VideoFrame, width: int, height: int) -> np.ndarray:
    """The whole frame scaled to ``width`` x ``height`` (area filter; unscaled when the size is its own) as RGB ``uint8``."""
    if isinstance(frame, av.VideoFrame):
        if supports(frame.format.name):
            return _scaled(frame, (0, 0, frame.width, frame.height), int(width), int(height))
        return _to_rgb8(frame, int(width), int(height))
    return _resize(np.asarray(frame), int(width), int(height))


def square_crop(frame: np.ndarray | av.VideoFrame, x0: int, y0: int, side: int, size: int) -> np.ndarray:
    """The square ``[x0, x0 + side) x [y0, y0 + side)`` of ``frame`` scaled to ``size`` x ``size`` RGB.

    Parameters
    ----------
    frame : ndarray (h, w, 3) uint8, or av.VideoFrame
        The frame.
    x0, y0, side : int
        The square, inside the frame. For a subsampled YUV frame ``x0``,
        ``y0`` and ``side`` should be even (whole chroma samples); otherwise
        the whole frame is converted first.
    size : int
        Output side (area filter; no scaling when ``size == side``). When
        ``side`` is ``size`` times a power of two (at least the chroma
        subsampling) the planes are halved and converted without swscale.

    Returns
    -------
    ndarray, shape (size, size, 3), uint8
        Pixel ``(u, v)`` of the output covers frame pixels ``x0 + u * side / size``
        onwards: a point at ``(u, v)`` in output pixels lies at
        ``(x0 + u * side / size, y0 + v * side / size)`` in the frame.
    """
    w, h = frame_size(frame)
    x0, y0, side, size = int(x0), int(y0), int(side), int(size)
    if not (0 <= x0 and 0 <= y0 and side > 0 and x0 + side <= w and y0 + side <= h and size > 0):
        raise ValueError(f"square {x0},{y0} side {side} is not inside the {w}x{h} frame")
    box = (x0, y0, x0 + side, y0 + side)
    if isinstance(frame, av.VideoFrame):
        if supports(frame.format.name) and aligned_box(box, frame.format.name, w, h) == box:
            j = halving_steps(side, side, size, size)
            rgb = _halved_rgb(frame, box, j) if j > 0 else None
            return rgb if rgb is not None else _scaled(frame, box, size, size)
        frame = _to_rgb8(frame, w, h)
    return _resize(np.asarray(frame)[y0:y0 + side, x0:x0 + side], size, size)


def shrunk(frame: np.ndarray | av.VideoFrame, max_side: int) -> tuple[np.ndarray, float]:
    """The whole frame scaled down so that its longer side is at most ``max_side``, as RGB ``uint8``.

    Returns
    -------
    rgb : ndarray, shape (h', w', 3), uint8
    scale : float
        ``w' / w`` (1.0 when the frame is small enough already); a point at
        ``p`` in ``rgb`` lies at ``p / scale`` in the frame (x and y scale alike
        up to rounding of the output size, which the returned scale ignores).
    """
    w, h = frame_size(frame)
    scale = min(1.0, float(max_side) / max(w, h))
    ow, oh = max(int(round(w * scale)), 1), max(int(round(h * scale)), 1)
    return resized(frame, ow, oh), ow / w


def as_rgb(frame: np.ndarray | av.VideoFrame) -> np.ndarray:
    """The whole frame as packed RGB ``uint8`` (:func:`~vdub_studio.media.decode.frame_to_rgb` of a decoded frame)."""
    if isinstance(frame, av.VideoFrame):
        from vdub_studio.media.decode import frame_to_rgb

        return frame_to_rgb(frame)
    return np.asarray(frame)


#: A box of a high-bit-depth frame is read this much larger on each side: swscale interpolates its
#: chroma from neighbouring samples, which the box's own edge lacks.
_READ_GROW = 4


def box_reader(frame: np.ndarray | av.VideoFrame):
    """``read((x0, y0, x1, y1)) -> (y1 - y0, x1 - x0, 3) uint8``: a box of the frame as RGB, converting only it.

    For a decoded 8-bit planar frame the box reads exactly the pixels of the
    whole frame's conversion (:mod:`vdub_studio.media.planes`); at higher bit
    depth a box grown by a few pixels is converted and cut, which gives the
    same pixels away from the frame's own edge. Other frames are converted
    whole, once.
    """
    if isinstance(frame, av.VideoFrame) and supports(frame.format.name):
        w, h = frame.width, frame.height
        deep = frame.format.components[0].bits > 8
        grow = _READ_GROW if deep else 0

        def read(box):
            x0, y0, x1, y1 = (int(v) for v in box)
            big = aligned_box((x0 - grow, y0 - grow, x1 + grow, y1 + grow), frame.format.name, w, h)
            rgb = read_box(frame, big)
            if deep:
                rgb = ((rgb.astype(np.uint32) * 255 + 32767) // 65535).astype(np.uint8)
            return rgb[y0 - big[1]:y1 - big[1], x0 - big[0]:x1 - big[0]]
        return read
    whole: list[np.ndarray] = []

    def read_whole(box):
        if not whole:
            whole.append(as_rgb(frame))
        x0, y0, x1, y1 = (int(v) for v in box)
        return whole[0][y0:y1, x0:x1]
    return read_whole
