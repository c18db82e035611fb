"""Rendering into decoded frames in their own format: only the mouth's box goes through RGB.

The export decodes each target frame as the decoder gives it (YUV, 8 to 12
bits), lets the renderer read the box it works in as RGB
(:func:`~vdub_studio.media.planes.read_box`), and writes back only the pixels
the render changed (:func:`~vdub_studio.media.planes.write_box`). The rest of
the frame is never converted: at 1080p the per-frame cost follows the mouth,
not the frame, and a 10-bit source keeps its samples (docs/architecture.md,
"Picture path").

A source deeper than 8 bits is rendered at its depth: the renderer reads the
box as 16-bit RGB, warps and blends it in float and returns a 16-bit patch
(:func:`~vdub_studio.render.mouth.render_mouth_patch`), so the mouth is not
quantised to 8 bits; the occluder test reads the same box rounded to 8 bits.
"""

from __future__ import annotations

import av
import numpy as np

from vdub_studio.media import planes
from vdub_studio.render.composite import to_u8

__all__ = ["can_edit", "render_into"]


def can_edit(pix_fmt: str, rotation: int) -> bool:
    """Whether frames of this format can be rendered into in place (planar YUV, no display rotation)."""
    return planes.supports(pix_fmt) and rotation % 360 == 0


class _BoxReader:
    """The renderer's frame source for one decoded frame: each box read once, at the source's depth.

    Calling it gives the box as 8-bit RGB; :meth:`deep` gives it as the source
    has it (``uint16`` above 8 bits, else the same 8-bit array).
    """

    def __init__(self, frame: av.VideoFrame) -> None:
        self.frame = frame
        self._boxes: dict[tuple[int, int, int, int], tuple[np.ndarray, np.ndarray]] = {}

    def aligned(self, box) -> tuple[tuple[int, int, int, int], np.ndarray, np.ndarray]:
        """``(aligned box, its RGB at the source's depth, the same in 8 bits)``."""
        f = self.frame
        a = planes.aligned_box(box, f.format.name, f.width, f.height)
        hit = self._boxes.get(a)
        if hit is None:
            rgb = planes.read_box(f, a)
            hit = self._boxes[a] = (rgb, to_u8(rgb))
        return (a, *hit)

    def _cut(self, box, img: np.ndarray, aligned) -> np.ndarray:
        x0, y0, x1, y1 = box
        return img[y0 - aligned[1]:y1 - aligned[1], x0 - aligned[0]:x1 - aligned[0]]

    def __call__(self, box: tuple[int, int, int, int]) -> np.ndarray:
        a, _, rgb8 = self.aligned(box)
        return self._cut(box, rgb8, a)

    def deep(self, box: tuple[int, int, int, int]) -> np.ndarray:
        a, rgb, _ = self.aligned(box)
        return self._cut(box, rgb, a)

    @property
    def is_deep(self) -> bool:
        return planes.rgb_format(self.frame.format.name) != "rgb24"


def _differs(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Per pixel, whether two (h, w, 3) images differ in any channel (cheaper than ``any(axis=2)``)."""
    d = a != b
    return d[..., 0] | d[..., 1] | d[..., 2]


def render_into(renderer, t: int, frame: av.VideoFrame) -> bool:
    """Render the synthesised mouth of frame ``t`` into the decoded ``frame`` (in place).

    Parameters
    ----------
    renderer : ShotRenderer
    t : int
    frame : av.VideoFrame
        Planar YUV (:func:`can_edit`).

    Returns
    -------
    bool
        Whether any pixel changed.
    """
    src = _BoxReader(frame)
    got = renderer.render_patch(t, src, (frame.height, frame.width), deep=src.deep if src.is_deep else None)
    if got is None:
        return False
    p = got[0]
    abox, crop, _ = src.aligned(p.roi)
    ax0, ay0 = abox[0], abox[1]
    x0, y0, x1, y1 = p.roi
    sl = np.s_[y0 - ay0:y1 - ay0, x0 - ax0:x1 - ax0]
    region = np.zeros(crop.shape[:2], bool)
    region[sl] = p.roi_region
    changed = region.copy()
    changed[sl] &= _differs(p.patch, crop[sl])
    if not changed.any():
        return False
    out = crop.copy()
    out[sl] = p.patch
    # only the changed pixels' box is converted back (the render's box also holds the jaw warp's reach)
    rows, cols = np.flatnonzero(changed.any(axis=1)), np.flatnonzero(changed.any(axis=0))
    box = planes.aligned_box((ax0 + int(cols[0]), ay0 + int(rows[0]), ax0 + int(cols[-1]) + 1,
                              ay0 + int(rows[-1]) + 1), frame.format.name, frame.width, frame.height)
    rel = np.s_[box[1] - ay0:box[3] - ay0, box[0] - ax0:box[2] - ax0]
    planes.write_box(frame, box, np.ascontiguousarray(out[rel]), changed[rel], region[rel])
    return True
