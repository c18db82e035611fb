"""One decode of the target for the stages that look only at the face (docs/architecture.md, "Face capture").

The appearance estimate unwraps every second tracked frame into texture space,
and the occlusion test learns the actor's mouth from 40 of them; both read
only the part of each frame the face mesh covers. Converting the whole decoded
frame to RGB for that cost more than the face's work at 1080p (12.5 ms a
frame), and decoding the shot once per consumer cost a decode each.
:func:`face_frames` decodes the target once, in its own pixel format, and on
the frames a consumer asks for converts only the face's box
(:func:`~vdub_studio.media.analysis.box_reader`, the same pixels a whole-frame
conversion gives) into a frame-sized buffer: ``(index, picture)`` where
``picture`` holds the face's box, and nothing else, until the next item. A
consumer that crops the face (:func:`~vdub_studio.render.texture.face_crop`)
sees exactly what it saw in the whole converted frame.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np

from vdub_studio.core.face_geometry import N_VERTICES
from vdub_studio.core.performance import FaceTrack

__all__ = ["FACE_MARGIN", "face_box", "face_frames"]

#: Pixels read beyond the face mesh's box on each side: the face crop's margin (3) and one more.
FACE_MARGIN = 4


def face_box(landmarks: np.ndarray, width: int, height: int, margin: int = FACE_MARGIN) -> tuple[int, int, int, int] | None:
    """``(x0, y0, x1, y1)`` around the face mesh's landmarks (pixels), grown by ``margin`` and clipped to the
    frame; None when the landmarks are not finite or the box is empty.

    Examples
    --------
    >>> face_box(np.array([[10.2, 20.0], [30.0, 41.5]]), 640, 360)
    (6, 16, 35, 47)
    """
    p = np.asarray(landmarks, np.float64)[:N_VERTICES, :2]
    if p.size == 0 or not np.isfinite(p).all():
        return None
    x0 = max(int(np.floor(p[:, 0].min())) - margin, 0)
    y0 = max(int(np.floor(p[:, 1].min())) - margin, 0)
    x1 = min(int(np.ceil(p[:, 0].max())) + margin + 1, int(width))
    y1 = min(int(np.ceil(p[:, 1].max())) + margin + 1, int(height))
    return (x0, y0, x1, y1) if x1 > x0 and y1 > y0 else None


def face_frames(path: str | Path, track: FaceTrack, wanted: Callable[[int, int], bool], *,
                visit: Callable[[int, np.ndarray], None] | None = None) -> Iterator[tuple[int, np.ndarray | None]]:
    """``(index, picture)`` for every frame of the shot, the face's box converted on the frames ``wanted``.

    Parameters
    ----------
    path : path-like
        The target clip (the clip ``track`` was captured from).
    track : FaceTrack
        Its capture: the face's box on each frame comes from its landmarks.
    wanted : callable
        ``wanted(position, index)``: whether the frame at ``position`` of the
        stream (counting from 0), timeline ``index``, is looked at.
    visit : callable, optional
        ``visit(index, picture)`` is called on each wanted frame before it is
        yielded (a second consumer of the same pass).

    Yields
    ------
    index : int
    picture : ndarray (h, w, 3) uint8, or None
        On a wanted frame with a face: a frame-sized RGB buffer of which only
        the face's box (:func:`face_box`) is written, valid until the next
        item (the buffer is reused); otherwise None. A rotated clip, or a
        pixel format that cannot be read by box, gives whole converted frames.
    """
    from vdub_studio.media import iter_frames, probe
    from vdub_studio.media.analysis import box_reader
    from vdub_studio.media.decode import iter_video_frames
    from vdub_studio.media.planes import supports
    from vdub_studio.pipeline.streams import prefetch

    info = probe(path)
    whole = bool(info.rotation % 360) or not supports(info.pix_fmt)
    buffer: np.ndarray | None = None
    frames = iter_frames(path) if whole else iter_video_frames(path)
    n = track.n_frames
    for pos, (t, frame) in enumerate(prefetch(frames)):   # decoding overlaps the consumers' work
        t = int(t)
        box = face_box(track.landmarks[t], track.width, track.height) if 0 <= t < n and wanted(pos, t) else None
        if box is None:
            yield t, None
            continue
        if whole:
            picture = np.asarray(frame)
        else:
            if buffer is None:
                buffer = np.empty((frame.height, frame.width, 3), np.uint8)
            x0, y0, x1, y1 = box
            buffer[y0:y1, x0:x1] = box_reader(frame)(box)
            picture = buffer
        if visit is not None:
            visit(t, picture)
        yield t, picture
