"""Where the previous/next event is, for Up/Down (Qt-free; the window moves the playhead)."""

from __future__ import annotations

import math

import numpy as np


def event_frames(events, fps: float, n_frames: int) -> list[int]:
    """Sorted unique frames where an event starts or the frame after it ends (its edit points)."""
    out = set()
    for e in events:
        for t in (e.start, e.end):
            f = int(np.floor(t * fps + 0.5))
            if 0 <= f < n_frames:
                out.add(f)
    return sorted(out)


def next_edit(events, frame: int, direction: int, fps: float, n_frames: int) -> int | None:
    """The next (``direction`` 1) or previous (-1) edit point from ``frame``; None when there is none."""
    points = event_frames(events, fps, n_frames)
    if direction > 0:
        later = [f for f in points if f > frame]
        return later[0] if later else None
    earlier = [f for f in points if f < frame]
    return earlier[-1] if earlier else None


def first_frame_in(start: float, fps: float, n_frames: int) -> int:
    """The first frame whose centre lies at or after ``start``: where an event's badge first shows."""
    return min(max(int(math.ceil(start * fps - 0.5 - 1e-9)), 0), max(n_frames - 1, 0))
