"""Where the viewers look: fit, the tracked mouth, or a zoom linked across the panels (Qt-free).

A view is (centre x, centre y, span across) in image pixels. Panels of
different clips (target and dubber) are linked through an *anchor* and a
*unit* of each: the tracked mouth centre and mouth width when the clip's
face track has the frame, else the image centre and width. A zoom made in one
panel is expressed in that panel's anchor/unit and replayed in the others,
so zooming on the actor's mouth zooms on the dubber's mouth too.
"""

from __future__ import annotations

import numpy as np

from vdub_studio.core.face_geometry import MOUTH_CENTRE, MOUTH_CORNERS

#: The landmarks the framing follows: the mouth corners, then the lips' centre pair (core.face_geometry).
MOUTH_POINTS: tuple[int, ...] = tuple(MOUTH_CORNERS) + tuple(MOUTH_CENTRE)
#: The mouth framing shows this many mouth widths across.
MOUTH_SPAN = 3.0
#: The pixel-ratio presets of the View menu (screen pixels per image pixel).
PIXEL_RATIOS = (1.0, 2.0, 4.0)


def mouth_anchor(track, frame: int) -> tuple[float, float, float] | None:
    """(centre x, centre y, width) of the mouth in ``frame`` of a face track, None where it has none."""
    if track is None or frame < 0 or frame >= int(track.n_frames) or not bool(track.valid[frame]):
        return None
    pts = np.asarray(track.landmarks[frame], dtype=np.float64)[list(MOUTH_POINTS), :2]
    if not np.isfinite(pts).all():
        return None
    width = float(np.linalg.norm(pts[0] - pts[1]))
    if width < 1.0:
        return None
    c = pts.mean(axis=0)
    return float(c[0]) + 0.5, float(c[1]) + 0.5, width


def image_anchor(size: tuple[int, int]) -> tuple[float, float, float]:
    """The fallback anchor: the image centre, and its width as the unit."""
    w, h = size
    return w / 2.0, h / 2.0, float(w)


def relative_view(view: tuple[float, float, float], anchor: tuple[float, float, float]) -> tuple[float, float, float]:
    """A view in units of ``anchor``: (dx, dy, span), each divided by the anchor's unit."""
    (cx, cy, span), (ax, ay, unit) = view, anchor
    return (cx - ax) / unit, (cy - ay) / unit, span / unit


def absolute_view(rel: tuple[float, float, float], anchor: tuple[float, float, float]) -> tuple[float, float, float]:
    """The inverse of :func:`relative_view` for another panel's anchor."""
    (dx, dy, s), (ax, ay, unit) = rel, anchor
    return ax + dx * unit, ay + dy * unit, s * unit
