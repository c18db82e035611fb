"""Choosing one face among several and keeping it over time.

The tracker reports faces in no stable order, so the chosen face is followed
by continuity: in each frame the face whose box centre is nearest the chosen
face's predicted centre (constant-velocity prediction), with a penalty for a
change of size, is taken; if none is close enough the frame has no chosen
face. Tracking runs forward and backward from the frame where the choice is
made.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

#: A face choice: None (the largest face), an index (faces ordered left to
#: right at the first frame where several appear), a pixel point ``(x, y)``
#: (the face nearest to it at the first frame with a face), or ``(frame, x, y)``.
FaceChoice = int | tuple[float, float] | tuple[int, float, float] | None

MAX_COST = 0.75
GAP_COST = 0.05
MAX_GAP_COST = 2.0


def boxes_of(points: np.ndarray) -> np.ndarray:
    """Bounding boxes ``(x0, y0, x1, y1)`` of landmark sets of shape (k, n, >=2)."""
    p = np.asarray(points)
    return np.concatenate([p[..., :2].min(axis=-2), p[..., :2].max(axis=-2)], axis=-1)


def _centre_size(box: np.ndarray) -> tuple[np.ndarray, float]:
    c = (box[..., :2] + box[..., 2:]) / 2
    wh = np.maximum(box[..., 2:] - box[..., :2], 1e-6)
    return c, np.sqrt(wh[..., 0] * wh[..., 1])


def _reference(boxes: Sequence[np.ndarray], face: FaceChoice) -> tuple[int, int]:
    """The frame and face index where the choice is made."""
    counts = np.array([len(b) for b in boxes])
    present = np.flatnonzero(counts > 0)
    t_first = int(present[0])
    if face is None:
        _, size = _centre_size(boxes[t_first])
        return t_first, int(np.argmax(size))
    if isinstance(face, (int, np.integer)) and not isinstance(face, bool):
        several = np.flatnonzero(counts > 1)
        t0 = int(several[0]) if several.size else t_first
        c, _ = _centre_size(boxes[t0])
        order = np.argsort(c[:, 0], kind="stable")
        if not 0 <= face < len(order):
            raise ValueError(f"face index {face} is out of range: frame {t0} shows {len(order)} face(s)")
        return t0, int(order[face])
    pt = tuple(face)
    if len(pt) == 2:
        t0, xy = t_first, np.array(pt, float)
    elif len(pt) == 3:
        want = int(pt[0])
        t0 = int(present[np.argmin(np.abs(present - want))])
        xy = np.array(pt[1:], float)
    else:
        raise ValueError(f"face must be None, an index, (x, y) or (frame, x, y), got {face!r}")
    b = boxes[t0]
    inside = (b[:, 0] <= xy[0]) & (xy[0] <= b[:, 2]) & (b[:, 1] <= xy[1]) & (xy[1] <= b[:, 3])
    c, size = _centre_size(b)
    dist = np.linalg.norm(c - xy, axis=1)
    if inside.any():
        dist = np.where(inside, dist, np.inf)
    return t0, int(np.argmin(dist))


def _follow(boxes: Sequence[np.ndarray], t0: int, j0: int, step: int, out: np.ndarray, single: bool) -> None:
    c, s = _centre_size(boxes[t0][j0])
    v = np.zeros(2)
    last = t0
    t = t0 + step
    while 0 <= t < len(boxes):
        b = boxes[t]
        if len(b):
            dt = abs(t - last)
            cj, sj = _centre_size(b)
            pred = c + v * dt
            cost = np.linalg.norm(cj - pred, axis=1) / s + np.abs(np.log(sj / s))
            j = int(np.argmin(cost))
            limit = min(MAX_COST + GAP_COST * (dt - 1), MAX_GAP_COST)
            if cost[j] <= limit or (single and len(b) == 1):
                out[t] = j
                new_v = (cj[j] - c) / dt
                v = 0.5 * v + 0.5 * new_v if dt == 1 else np.zeros(2)
                c, s, last = cj[j], float(sj[j]), t
        t += step


def choose_face(boxes: Sequence[np.ndarray], *, face: FaceChoice = None) -> np.ndarray:
    """Pick one face per frame, consistently over time.

    Parameters
    ----------
    boxes : sequence of ndarray, each of shape (k_t, 4)
        Per frame, the boxes ``(x0, y0, x1, y1)`` of the faces seen (k_t may be 0).
    face : FaceChoice
        Which face to follow (see :data:`FaceChoice`); default the largest one.

    Returns
    -------
    ndarray, shape (f,), int
        Per frame the index into that frame's boxes, or -1 where the chosen face
        was not seen. In a shot that never shows more than one face, every face
        seen is taken.

    Raises
    ------
    ValueError
        If ``face`` is malformed or names a face that does not exist.

    Examples
    --------
    >>> a = np.array([[0, 0, 10, 10], [50, 0, 60, 10.]])
    >>> b = np.array([[52, 0, 62, 10], [2, 0, 12, 10.]])
    >>> choose_face([a, b], face=1).tolist()
    [1, 0]
    """
    out = np.full(len(boxes), -1, dtype=np.int64)
    counts = [len(b) for b in boxes]
    if not any(counts):
        return out
    boxes = [np.asarray(b, float).reshape(-1, 4) for b in boxes]
    t0, j0 = _reference(boxes, face)
    out[t0] = j0
    single = max(counts) == 1
    _follow(boxes, t0, j0, +1, out, single)
    _follow(boxes, t0, j0, -1, out, single)
    return out
