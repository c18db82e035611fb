"""Decoded frames kept in their own pixel format: a box read as RGB, a rendered box written back.

An export that changes only the mouth should not convert the whole frame to RGB
and back (at 1080p that cost more than the mouth's render, and it passed a
10-bit source through 8 bits). Here the frame stays as the decoder gave it (YUV
planar, 8 to 16 bits): :func:`read_box` converts only a box of it to RGB, and
:func:`write_box` converts a rendered RGB box back to the frame's format and
stores only the pixels (luma samples, and the chroma samples they share) that
the render changed. Everything else keeps the decoder's samples bit for bit, so
an encoder fed the frame sees exactly what it would see in a plain transcode.

The conversion uses the frame's own matrix and range, the same swscale path as
:func:`~vdub_studio.media.decode.frame_to_rgb` for the whole frame, so a box
reads exactly the pixels a whole-frame conversion gives (chroma is upsampled
by swscale's unscaled converters sample by sample; boxes are aligned to the
chroma grid).
"""

from __future__ import annotations

import av
import numpy as np

__all__ = ["supports", "chroma_shift", "aligned_box", "read_box", "write_box", "copy_frame", "plane_arrays",
           "rgb_format"]

#: Planar YUV formats handled in place (others are converted to RGB whole).
_PLANAR = {"yuv420p": (1, 1, 1), "yuvj420p": (1, 1, 1), "yuv422p": (1, 0, 1), "yuvj422p": (1, 0, 1),
           "yuv444p": (0, 0, 1), "yuvj444p": (0, 0, 1),
           "yuv420p10le": (1, 1, 2), "yuv422p10le": (1, 0, 2), "yuv444p10le": (0, 0, 2),
           "yuv420p12le": (1, 1, 2), "yuv422p12le": (1, 0, 2), "yuv444p12le": (0, 0, 2),
           "yuva444p10le": (0, 0, 2), "yuva444p12le": (0, 0, 2)}


def supports(fmt: str) -> bool:
    """Whether frames of pixel format ``fmt`` can be edited in place by box."""
    return fmt in _PLANAR


def chroma_shift(fmt: str) -> tuple[int, int]:
    """``(log2 horizontal, log2 vertical)`` chroma subsampling of a planar format."""
    sx, sy, _ = _PLANAR[fmt]
    return sx, sy


def rgb_format(fmt: str) -> str:
    """The packed RGB format a box of ``fmt`` is read in: ``rgb24`` for 8 bits, ``rgb48le`` above."""
    return "rgb48le" if _PLANAR[fmt][2] == 2 else "rgb24"


def aligned_box(box: tuple[int, int, int, int], fmt: str, width: int, height: int) -> tuple[int, int, int, int]:
    """``box`` grown outward to whole chroma samples of ``fmt`` (and clipped to the frame).

    Examples
    --------
    >>> aligned_box((3, 5, 10, 9), "yuv420p", 64, 48)
    (2, 4, 10, 10)
    """
    sx, sy = chroma_shift(fmt)
    mx, my = (1 << sx) - 1, (1 << sy) - 1
    x0, y0, x1, y1 = (int(v) for v in box)
    x0, y0 = max(x0 & ~mx, 0), max(y0 & ~my, 0)
    x1, y1 = min((x1 + mx) & ~mx, int(width)), min((y1 + my) & ~my, int(height))
    return x0, y0, x1, y1


def plane_arrays(frame: av.VideoFrame) -> list[np.ndarray]:
    """Views of a planar frame's planes as 2-D arrays (rows padded to ``line_size`` cut off); writable."""
    dtype = np.uint16 if _PLANAR[frame.format.name][2] == 2 else np.uint8
    out = []
    for p in frame.planes:
        a = np.frombuffer(p, dtype)
        per_row = p.line_size // a.itemsize
        out.append(a.reshape(-1, per_row)[: p.height, : p.width])
    return out


def copy_frame(frame: av.VideoFrame) -> av.VideoFrame:
    """A new frame with the same samples, format, timestamps and colour tags (its own buffers)."""
    new = av.VideoFrame(frame.width, frame.height, frame.format.name)
    for dst, src in zip(plane_arrays(new), plane_arrays(frame)):
        dst[...] = src
    _copy_props(frame, new)
    return new


def _copy_props(src: av.VideoFrame, dst: av.VideoFrame) -> None:
    dst.pts = src.pts
    if src.time_base is not None:
        dst.time_base = src.time_base
    dst.colorspace, dst.color_range = src.colorspace, src.color_range
    dst.color_primaries, dst.color_trc = src.color_primaries, src.color_trc


def _sub(frame: av.VideoFrame, box: tuple[int, int, int, int]) -> av.VideoFrame:
    """A new frame holding ``box`` of ``frame`` (aligned), in the same format and colour tags."""
    x0, y0, x1, y1 = box
    sx, sy = chroma_shift(frame.format.name)
    sub = av.VideoFrame(x1 - x0, y1 - y0, frame.format.name)
    src = plane_arrays(frame)
    for i, dst in enumerate(plane_arrays(sub)):
        if i in (1, 2):
            dst[...] = src[i][y0 >> sy:(y1 + (1 << sy) - 1) >> sy, x0 >> sx:(x1 + (1 << sx) - 1) >> sx]
        else:
            dst[...] = src[i][y0:y1, x0:x1]
    _copy_props(frame, sub)
    return sub


def _colour_args(frame: av.VideoFrame) -> dict:
    """swscale's matrix and range for ``frame``: its own tags (unspecified: swscale's defaults)."""
    args = {}
    if frame.colorspace not in (0, 2):  # RGB / unspecified: swscale's default matrix, as frame_to_rgb
        args["src_colorspace"] = frame.colorspace
    if frame.color_range == 2:  # full ("JPEG") range
        args["src_color_range"] = 2
    return args


def _chroma_any(mask: np.ndarray, sy: int, sx: int) -> np.ndarray:
    """Per chroma sample, whether any of the luma pixels sharing it is set (``mask`` a whole number of samples).

    Examples
    --------
    >>> m = np.zeros((2, 4), bool); m[1, 3] = True
    >>> _chroma_any(m, 1, 1).tolist()
    [[False, True]]
    """
    out = mask[::1 << sy, ::1 << sx].copy()
    for dy in range(1 << sy):
        for dx in range(1 << sx):
            if dy or dx:
                out |= mask[dy::1 << sy, dx::1 << sx]
    return out


def _chroma_all(mask: np.ndarray, sy: int, sx: int) -> np.ndarray:
    """Per chroma sample, whether all the luma pixels sharing it are set."""
    return ~_chroma_any(~mask, sy, sx)


def read_box(frame: av.VideoFrame, box: tuple[int, int, int, int]) -> np.ndarray:
    """Box ``(x0, y0, x1, y1)`` (aligned, :func:`aligned_box`) of a planar frame as packed RGB.

    Returns
    -------
    ndarray, shape (y1 - y0, x1 - x0, 3)
        ``uint8`` for 8-bit formats, ``uint16`` (full 16-bit scale) above.
    """
    sub = _sub(frame, box)
    # one thread: a box is small, and a threaded swscale context is set up anew for every box (ms each)
    return sub.to_ndarray(format=rgb_format(frame.format.name), threads=1, **_colour_args(frame))


def write_box(frame: av.VideoFrame, box: tuple[int, int, int, int], rgb: np.ndarray, changed: np.ndarray,
              region: np.ndarray | None = None) -> None:
    """Store rendered RGB ``rgb`` of ``box`` into ``frame`` (in place), only where ``changed``.

    Luma samples are written where ``changed``; a chroma sample where one of
    the pixels sharing it changed and all of them lie in ``region`` (default:
    ``changed``), so a pixel outside ``region`` keeps both its luma and its
    chroma samples: it decodes exactly as before. Buffers the decoder still references are
    copied first (``make_writable``), so its later frames are not disturbed.

    Parameters
    ----------
    frame : av.VideoFrame
        Planar YUV (:func:`supports`).
    box : (x0, y0, x1, y1)
        Aligned to the chroma grid (:func:`aligned_box`).
    rgb : ndarray, shape (y1 - y0, x1 - x0, 3), uint8 or uint16
        As :func:`read_box` returns (uint8 is widened for a deeper frame).
    changed : ndarray, shape (y1 - y0, x1 - x0), bool
    region : ndarray, shape (y1 - y0, x1 - x0), bool, optional
        Where the render may change the frame (a superset of ``changed``).
    """
    fmt = frame.format.name
    x0, y0, x1, y1 = box
    h, w = y1 - y0, x1 - x0
    if rgb.shape != (h, w, 3) or changed.shape != (h, w):
        raise ValueError(f"box {box} needs an RGB ({h}, {w}, 3) and a mask ({h}, {w}), got {rgb.shape}, "
                         f"{changed.shape}")
    if not changed.any():
        return
    want = rgb_format(fmt)
    if want == "rgb48le" and rgb.dtype == np.uint8:
        rgb = rgb.astype(np.uint16) * np.uint16(257)
    elif want == "rgb24" and rgb.dtype != np.uint8:
        rgb = ((rgb.astype(np.uint32) * 255 + 32767) // 65535).astype(np.uint8)
    args = _colour_args(frame)
    packed = av.VideoFrame.from_ndarray(np.ascontiguousarray(rgb), format=want)
    yuv = packed.reformat(format=fmt, dst_colorspace=args.get("src_colorspace"),
                          dst_color_range=args.get("src_color_range"), threads=1)
    sx, sy = chroma_shift(fmt)
    new = plane_arrays(yuv)
    frame.make_writable()
    dst = plane_arrays(frame)
    allowed = np.asarray(changed if region is None else region, bool) | np.asarray(changed, bool)
    region = np.asarray(changed, bool)
    # np.copyto(where=): the same samples as boolean indexing, without gathering them
    np.copyto(dst[0][y0:y1, x0:x1], new[0], where=region)
    if len(new) > 3:  # alpha: what the render drew is opaque as the source was
        np.copyto(dst[3][y0:y1, x0:x1], new[3], where=region)
    cy, cx = -(-h >> sy) if sy else h, -(-w >> sx) if sx else w
    c = np.zeros((cy << sy, cx << sx), bool)
    c[:h, :w] = region
    inside = np.zeros((cy << sy, cx << sx), bool)
    inside[:h, :w] = allowed
    c = _chroma_any(c, sy, sx) & _chroma_all(inside, sy, sx)
    for i in (1, 2):
        np.copyto(dst[i][y0 >> sy:(y0 >> sy) + cy, x0 >> sx:(x0 >> sx) + cx], new[i][:cy, :cx], where=c)
