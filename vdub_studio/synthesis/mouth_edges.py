"""Where an audio-driven utterance starts and ends, and the actor's rest (docs/audio_driven.md).

Two rules of the audio-driven mouth (:func:`~vdub_studio.synthesis.audio_drive.drive_from_audio`)
that are about the silences rather than the choice of frames:

- **Utterance edges** (:func:`edge_ramp`, :func:`ramp_edges`): speakers open
  the mouth 100-300 ms before the acoustic onset of an utterance and close it
  after its end (Chandrasekaran et al. 2009, PLoS Comput Biol 5(7)). A silence
  is therefore still only away from its edges: in the last ``lead_s`` before
  speech the mouth ramps from the rest pose toward a ready pose, in the first
  ``lag_s`` after speech it ramps from the last spoken pose back to rest, and
  every other frame of the silence is the rest pose exactly (no motion).
- **A relaxed rest** (:func:`relaxed_rest`): a silence is the actor's rest
  pose; where the actor rests with parted lips in the shot (the silent frames
  of the actor's own dialogue), that relaxed pose rather than a closed one.

Pure: arrays in, arrays out.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from vdub_studio.core.performance import ARKIT_NAMES, MOUTH_NAMES


#: The onset edge (s): the mouth ramps open in the last 300 ms of a silence before speech, the upper end
#: of the 100-300 ms of the literature. Chosen on the GRID pair of ``vdub-studio bench audio-driven``
#: (0.1, 0.2, 0.3 s) and reported on the 512x512 pair (docs/benchmarks.md, audio-driven section).
EDGE_LEAD_S = 0.3

#: The offset edge (s): none. A closing ramp after speech (40-200 ms) lowered the GRID pair's
#: correlation (its dubber closes at once) and moved its silences more; not kept (docs/benchmarks.md).
EDGE_LAG_S = 0.0

#: How far the onset ramps toward the actor's speech-ready pose (0.25, chosen on the GRID pair among
#: 0.25-1): more opens the mouth further before the sound but moves the silence beyond the original's.
EDGE_OPEN = 0.25

#: Silent frames of the actor's own dialogue needed to call the actor's rest relaxed (0.2 s at 25 fps).
RELAXED_MIN_FRAMES = 5


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    padded = np.concatenate([[False], np.asarray(mask, bool), [False]])
    d = np.diff(padded.astype(int))
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)))


def edge_ramp(silent: np.ndarray, fps: float, *, lead_s: float, lag_s: float) -> tuple[np.ndarray, np.ndarray]:
    """How far each silent frame is into an utterance's edge: the onset and offset ramps, each in [0, 1].

    The *edge* of a silence is its last ``round(lead_s * fps)`` frames before
    speech (the onset ramp rises toward 1 at the first spoken frame) and its
    first ``round(lag_s * fps)`` frames after speech (the offset ramp falls from
    1 after the last spoken frame); both follow a raised cosine. The shot's own
    start and end are not edges (no utterance there). Where a silence is
    shorter than its two edges, each frame keeps the larger ramp. Every other
    frame, and every spoken frame, is 0: the middle of a silence is still.

    Parameters
    ----------
    silent : ndarray of bool, shape (f,)
    fps : float
    lead_s, lag_s : float
        Lengths of the two edges in seconds (0: none).

    Returns
    -------
    (ndarray, ndarray)
        The onset and the offset ramp, shape (f,) each; 0 outside the edges.

    Examples
    --------
    >>> on, off = edge_ramp(np.array([1, 1, 1, 1, 0, 0, 1, 1, 1, 1], bool), 25.0, lead_s=0.08, lag_s=0.04)
    >>> on.round(2).tolist(), off.round(2).tolist()
    ([0.0, 0.0, 0.25, 0.75, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0])
    """
    if not fps > 0:
        raise ValueError(f"need fps > 0, got {fps}")
    silent = np.asarray(silent, bool)
    f = silent.size
    lead, lag = max(int(round(lead_s * fps)), 0), max(int(round(lag_s * fps)), 0)
    onset, offset = np.zeros(f), np.zeros(f)
    for a, b in _runs(silent):
        if b < f and lead:
            k = min(lead, b - a)
            # frame b - j (j = 1..lead) takes 0.5 + 0.5 cos(pi j / (lead + 1)) ... rising toward b
            j = np.arange(k, 0, -1)
            onset[b - k:b] = 0.5 + 0.5 * np.cos(np.pi * j / (lead + 1))
        if a > 0 and lag:
            k = min(lag, b - a)
            j = np.arange(1, k + 1)
            offset[a:a + k] = 0.5 + 0.5 * np.cos(np.pi * j / (lag + 1))
    both = (onset > 0) & (offset > 0)
    onset[both & (offset > onset)] = 0.0
    offset[both & (onset >= offset) & (onset > 0)] = 0.0
    return onset, offset


def ramp_edges(weights: np.ndarray, silent: np.ndarray, rest: np.ndarray, onset: np.ndarray, offset: np.ndarray,
               *, ready: np.ndarray | None = None, open_amount: float = 0.0,
               columns: Sequence[int] | None = None) -> np.ndarray:
    """The edge frames of the silences: rest ramped toward the pose on the speech side.

    In an onset edge the target is the first spoken frame's weights moved by
    ``open_amount`` toward ``ready`` (the actor's speech-ready pose, e.g. the
    median of the actor's speaking frames): the mouth opens before the sound,
    also before an utterance that starts with a closure. In an offset edge the
    target is the last spoken frame's weights. Frame ``t`` of an edge is
    ``rest + ramp[t] * (target - rest)`` in the ramped ``columns`` (the other
    curves stay at rest: only the mouth gets ready); silent frames outside
    the edges are ``rest`` exactly; spoken frames are not changed.

    Parameters
    ----------
    weights : ndarray, shape (f, k)
        Not modified.
    silent : ndarray of bool, shape (f,)
    rest : ndarray, shape (k,)
    onset, offset : ndarray, shape (f,)
        :func:`edge_ramp`.
    ready : ndarray, shape (k,), optional
        The speech-ready pose (default: no pull, as ``open_amount = 0``).
    open_amount : float
        0: the onset ramps toward the first spoken pose; 1: toward ``ready``.
    columns : sequence of int, optional
        The curves that ramp (default: all).

    Returns
    -------
    ndarray, shape (f, k)

    Examples
    --------
    >>> w = np.zeros((5, 1)); w[3:] = 1.0
    >>> on, off = edge_ramp(np.array([1, 1, 1, 0, 0], bool), 25.0, lead_s=0.08, lag_s=0.0)
    >>> ramp_edges(w, np.array([1, 1, 1, 0, 0], bool), np.zeros(1), on, off)[:, 0].round(2).tolist()
    [0.0, 0.25, 0.75, 1.0, 1.0]
    """
    w = np.array(weights, dtype=np.float64, copy=True)
    silent = np.asarray(silent, bool)
    rest = np.asarray(rest, np.float64)
    w[silent] = rest
    f = len(w)
    moved = np.zeros(w.shape[1], bool)
    moved[np.arange(w.shape[1]) if columns is None else np.asarray(columns, dtype=np.intp)] = True
    for a, b in _runs(silent):
        if b < f and onset[b - 1] > 0:
            target = np.where(moved, w[b], rest)
            if ready is not None and open_amount:
                target = np.where(moved, target + float(open_amount) * (np.asarray(ready, np.float64) - target), rest)
            sl = slice(a, b)
            r = onset[sl][:, None]
            w[sl] = np.where(r > 0, rest + r * (target - rest), w[sl])
        if a > 0 and offset[a] > 0:
            target = np.where(moved, w[a - 1], rest)
            sl = slice(a, b)
            r = offset[sl][:, None]
            w[sl] = np.where(r > 0, rest + r * (target - rest), w[sl])
    return np.clip(w, 0.0, 1.0)


def relaxed_rest(weights: np.ndarray, gap: np.ndarray, silent: np.ndarray, *, closed_ratio: float,
                 columns: Sequence[int] | None = None, min_frames: int = RELAXED_MIN_FRAMES) -> int | None:
    """The actor's own rest frame where the actor rests with parted lips, else None.

    Where the actor is silent in the shot (``silent``: at least ``min_frames``
    valid frames) and the median inner-lip gap of those frames is above
    ``closed_ratio``, the actor's rest is relaxed rather than closed; the frame
    returned is the medoid of those silent frames (the one whose mouth weights
    are nearest their median): a real pose of the actor at rest.

    Parameters
    ----------
    weights : ndarray, shape (n, k)
    gap : ndarray, shape (n,)
        The tracked inner-lip gap of each frame (NaN where untracked).
    silent : ndarray of bool, shape (n,)
        The actor's silent frames (from the actor's own phones).
    closed_ratio : float
        The gap at or below which lips count as closed.
    columns : sequence of int, optional
        The mouth columns compared (default: the mouth set of the ARKit order).
    min_frames : int

    Returns
    -------
    int or None
        The rest frame, or None where the actor's rest is closed or unknown.

    Examples
    --------
    >>> w = np.zeros((8, 52)); w[:, 25] = np.arange(8) / 10
    >>> relaxed_rest(w, np.arange(8) / 10, np.array([0, 0, 1, 1, 1, 1, 1, 0], bool), closed_ratio=0.02)
    4
    >>> relaxed_rest(w, np.zeros(8), np.ones(8, bool), closed_ratio=0.02) is None
    True
    """
    w = np.asarray(weights, np.float64)
    g = np.asarray(gap, np.float64)
    cols = np.asarray([ARKIT_NAMES.index(n) for n in MOUTH_NAMES] if columns is None else columns, dtype=np.intp)
    ok = np.asarray(silent, bool) & np.isfinite(g) & np.isfinite(w).all(axis=1)
    if ok.sum() < max(int(min_frames), 1) or not np.median(g[ok]) > closed_ratio:
        return None
    idx = np.flatnonzero(ok)
    m = w[idx][:, cols]
    return int(idx[np.argmin(np.linalg.norm(m - np.median(m, axis=0), axis=1))])
