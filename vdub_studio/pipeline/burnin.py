"""Timecode burn-in for review renders: each frame's SMPTE timecode and frame number at the foot of each panel.

The timecode is the target's own where it carries a start timecode
(:func:`vdub_studio.media.timecode.source_timecode`), else counted from
00:00:00:00; drop-frame at 29.97 and 59.94 (:mod:`vdub_studio.core.timecode`),
so a reviewer's note names the same frame as the editor and the edit suite
(docs/user_guide.md, "Export").
"""

from __future__ import annotations

from fractions import Fraction

import cv2
import numpy as np

from vdub_studio.core.timecode import frame_to_timecode, timecode_to_frame
from vdub_studio.media import probe
from vdub_studio.media.timecode import source_timecode
from vdub_studio.pipeline.contact import draw_label


def start_frame(path) -> int:
    """The target's first frame as a timecode frame count (0 when it carries no timecode or a malformed one).

    Raises
    ------
    MediaError
        If the file cannot be opened as media.
    """
    tc = source_timecode(path)
    if not tc:
        return 0
    try:
        return timecode_to_frame(tc, probe(path).fps)
    except ValueError:
        return 0


def caption(t: int, fps: float | Fraction, tc_start: int = 0) -> str:
    """The burn-in text of target frame ``t``: its timecode and its frame number.

    Examples
    --------
    >>> caption(30, 25, 90000)
    '01:00:01:05  frame 30'
    """
    return f"{frame_to_timecode(int(tc_start) + int(t), fps)}  frame {int(t)}"


def caption_scale(height: int) -> float:
    """Font scale of the burn-in: legible from a 360-line proxy up (about 1/40 of the height)."""
    return max(0.45, height / 900.0)


def _baseline(height: int) -> tuple[int, int]:
    """(baseline row, text height) of the burn-in in a frame ``height`` high."""
    (_, th), base = cv2.getTextSize("00:00:00:00", cv2.FONT_HERSHEY_SIMPLEX, caption_scale(height), 1)
    return height - max(base, 4) - 4, th


def band_rows(height: int) -> tuple[int, int]:
    """Rows ``[y0, y1)`` the burn-in may touch at the foot of a frame ``height`` high."""
    y, th = _baseline(height)
    return max(y - th - 3, 0), height


def burn_in(frame: np.ndarray, text: str, panels: list[tuple[int, int]] | None = None) -> np.ndarray:
    """A copy of ``frame`` with ``text`` drawn at the foot of each panel ``(x, width)`` (default: the whole frame).

    White letters with a dark outline (:func:`vdub_studio.pipeline.contact.draw_label`),
    6 px from the panel's left edge, inside :func:`band_rows`.
    """
    out = np.array(frame, copy=True)
    h, w = out.shape[:2]
    y, _ = _baseline(h)
    for x, pw in panels or [(0, w)]:
        out[:, x:x + pw] = draw_label(out[:, x:x + pw], text, (6, y), caption_scale(h))
    return out
