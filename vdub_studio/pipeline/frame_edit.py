"""Rendering into decoded frames in their own format: only the mouth's box goes through RGB.

The export decodes each target frame as the decoder gives it (YUV, 8 to 12
bits), lets the renderer read the box it works in as RGB
(:func:`~vdub_studio.media.planes.read_box`), and writes back only the pixels
the render changed (:func:`~vdub_studio.media.planes.write_box`). The rest of
the frame is never converted: at 1080p the per-frame cost follows the mouth,
not the frame, and a 10-bit source keeps its samples (docs/architecture.md,
"Picture path").

For a source deeper than 8 bits the renderer still draws in 8 bits; what it
changes is applied to the source's own samples (``deep + 257 x (rendered -
crop8)``), so where the render leaves a pixel, or changes it only a little (the
feathered edge), the source's low bits stay.
"""

from __future__ import annotations

import av
import numpy as np

from vdub_studio.media import planes

__all__ = ["can_edit", "render_into"]


def can_edit(pix_fmt: str, rotation: int) -> bool:
    """Whether frames of this format can be rendered into in place (planar YUV, no display rotation)."""
    return planes.supports(pix_fmt) and rotation % 360 == 0


class _BoxReader:
    """The renderer's frame source for one decoded frame: remembers the box it read."""

    def __init__(self, frame: av.VideoFrame) -> None:
        self.frame = frame
        self.box: tuple[int, int, int, int] | None = None
        self.deep: np.ndarray | None = None
        self.crop8: np.ndarray | None = None

    def __call__(self, box: tuple[int, int, int, int]) -> np.ndarray:
        f = self.frame
        self.box = planes.aligned_box(box, f.format.name, f.width, f.height)
        rgb = planes.read_box(f, self.box)
        if rgb.dtype == np.uint16:
            self.deep = rgb
            rgb = ((rgb.astype(np.uint32) * 255 + 32767) // 65535).astype(np.uint8)
        self.crop8 = rgb
        ax0, ay0 = self.box[0], self.box[1]
        x0, y0, x1, y1 = box
        return rgb[y0 - ay0:y1 - ay0, x0 - ax0:x1 - ax0]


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
    got = renderer.render_patch(t, src, (frame.height, frame.width))
    if got is None or src.box is None:
        return False
    p = got[0]
    ax0, ay0 = src.box[0], src.box[1]
    x0, y0, x1, y1 = p.roi
    sl = np.s_[y0 - ay0:y1 - ay0, x0 - ax0:x1 - ax0]
    crop8 = src.crop8
    region = np.zeros(crop8.shape[:2], bool)
    region[sl] = p.roi_region
    changed = region.copy()
    changed[sl] &= np.any(p.patch != crop8[sl], axis=2)
    if not changed.any():
        return False
    if src.deep is None:
        out = crop8.copy()
        out[sl] = p.patch
    else:
        # the render's change applied to the source's own samples (its low bits stay)
        out = src.deep.copy()
        delta = (p.patch.astype(np.int32) - crop8[sl].astype(np.int32)) * 257
        out[sl] = np.clip(src.deep[sl].astype(np.int32) + delta, 0, 65535).astype(np.uint16)
    # only the changed pixels' box is converted back (the render's box also holds the jaw warp's reach)
    rows, cols = np.flatnonzero(changed.any(axis=1)), np.flatnonzero(changed.any(axis=0))
    box = planes.aligned_box((ax0 + int(cols[0]), ay0 + int(rows[0]), ax0 + int(cols[-1]) + 1,
                              ay0 + int(rows[-1]) + 1), frame.format.name, frame.width, frame.height)
    rel = np.s_[box[1] - ay0:box[3] - ay0, box[0] - ax0:box[2] - ax0]
    planes.write_box(frame, box, np.ascontiguousarray(out[rel]), changed[rel], region[rel])
    return True
