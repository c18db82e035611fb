"""Mapping source frames (possibly at a variable rate) onto a constant-rate timeline.

Timeline frame ``t`` starts at ``t / fps`` seconds after the first source frame. It shows
the source frame that is on screen at that instant: the *latest source frame whose
timestamp is not after it* ("nearest earlier"). Where the source runs slower than the
timeline a frame is shown twice (duplicated); where it runs faster, frames are dropped.

A source timestamp up to a quarter of a timeline frame late still counts as "not after"
(:data:`JITTER`): timestamps rounded to a millisecond time base, or a camera's jitter,
must not turn a constant-rate clip into duplicates and drops.
"""

from __future__ import annotations

import os
from fractions import Fraction

import numpy as np

from vdub_studio.media.probe import probe, video_index

#: Lateness, in timeline frames, that a source timestamp may have and still be "on time".
JITTER = 0.25


def map_times(times: np.ndarray, fps: Fraction, n_frames: int, *, jitter: float = JITTER) -> np.ndarray:
    """Source-frame index for every timeline frame (nearest earlier by timestamp).

    Parameters
    ----------
    times : ndarray of float, shape (n_source,)
        Sorted start times of the source frames in seconds, the first being 0.
    fps : Fraction
        Timeline rate.
    n_frames : int
        Timeline length.
    jitter : float
        Tolerated lateness of a source timestamp, in timeline frames.

    Returns
    -------
    ndarray of int64, shape (n_frames,)
        ``mapping[t]`` is the source frame shown at timeline frame ``t``.

    Examples
    --------
    >>> map_times(np.array([0.0, 0.1, 0.25, 0.3]), Fraction(10), 4).tolist()  # 1 shown twice, 2 dropped
    [0, 1, 1, 3]
    """
    times = np.asarray(times, dtype=np.float64)
    if times.ndim != 1 or times.size == 0:
        raise ValueError("times must be a non-empty 1-D array")
    if np.any(np.diff(times) < 0):
        raise ValueError("times must be sorted")
    if fps <= 0:
        raise ValueError(f"fps must be positive, got {fps}")
    grid = (np.arange(n_frames, dtype=np.float64) + jitter) / float(fps)
    idx = np.searchsorted(times, grid, side="right") - 1
    return np.clip(idx, 0, times.size - 1).astype(np.int64)


def timeline_length(duration: float, fps: Fraction) -> int:
    """Frames of a timeline at ``fps`` that cover ``duration`` seconds (at least one)."""
    return max(1, round(Fraction(duration) * Fraction(fps)))


def timeline_mapping(path: str | os.PathLike, fps: Fraction | int | None = None) -> np.ndarray:
    """Which source frame of ``path`` each frame of its constant-rate timeline shows.

    Parameters
    ----------
    path : path-like
        A video file.
    fps : Fraction or int, optional
        Timeline rate; defaults to :attr:`MediaInfo.fps` of the file.

    Returns
    -------
    ndarray of int64, shape (n_timeline,), read-only
        ``mapping[t]`` is the index (in presentation order) of the source frame shown
        at timeline frame ``t``. For a constant-rate clip on its own rate it is
        ``arange(n_frames)``. The timeline has ``round(duration * fps)`` frames.

    Raises
    ------
    MediaError
        If the file is missing, not media, or has no video stream.
    """
    info = probe(path)
    rate = info.fps if fps is None else Fraction(fps)
    if rate <= 0:
        raise ValueError(f"fps must be positive, got {fps}")
    index = video_index(path)
    mapping = map_times(index.times(), rate, timeline_length(info.duration, rate))
    mapping.setflags(write=False)
    return mapping
