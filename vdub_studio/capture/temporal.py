"""Temporal clean-up of per-frame tracks: gap interpolation and zero-lag smoothing."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import savgol_filter


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Half-open ``[start, stop)`` ranges of consecutive True entries.

    Examples
    --------
    >>> runs(np.array([0, 1, 1, 0, 1], bool))
    [(1, 3), (4, 5)]
    """
    m = np.concatenate([[False], np.asarray(mask, bool), [False]])
    edges = np.flatnonzero(m[1:] != m[:-1])
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2])]


def short_gaps(valid: np.ndarray, max_gap: int) -> list[tuple[int, int]]:
    """Interior runs of invalid frames no longer than ``max_gap`` frames.

    A gap counts only when valid frames lie on both sides of it; leading and
    trailing gaps are never filled.
    """
    valid = np.asarray(valid, bool)
    if max_gap <= 0:
        return []
    return [(a, b) for a, b in runs(~valid) if a > 0 and b < len(valid) and b - a <= max_gap]


def interpolate_gaps(values: np.ndarray, gaps: list[tuple[int, int]]) -> np.ndarray:
    """Fill each gap ``[a, b)`` linearly between frames ``a - 1`` and ``b``.

    Parameters
    ----------
    values : ndarray, shape (f, ...)
        Per-frame values; frames ``a - 1`` and ``b`` of every gap must be finite.
    gaps : list of (int, int)
        From :func:`short_gaps`.

    Returns
    -------
    ndarray
        A float copy of ``values`` with the gaps filled.
    """
    out = np.array(values, dtype=np.result_type(values, np.float32), copy=True)
    for a, b in gaps:
        left, right = out[a - 1], out[b]
        t = (np.arange(1, b - a + 1, dtype=out.dtype) / (b - a + 1)).reshape((-1,) + (1,) * (out.ndim - 1))
        out[a:b] = left + (right - left) * t
    return out


@dataclass(frozen=True)
class TemporalFilter:
    """A Savitzky-Golay smoother applied over each run of valid frames.

    The filter is symmetric in time, so it has no lag: a polynomial of degree
    up to ``polyorder`` (a ramp, for example) passes unchanged, and a step
    stays centred where it was. Runs shorter than the window use the largest
    odd window that fits; runs no longer than ``polyorder`` are left as they are.

    Parameters
    ----------
    window_s : float
        Window length in seconds (rounded to an odd number of frames, at least 3).
    polyorder : int
        Degree of the local polynomial.
    """

    window_s: float = 0.2
    polyorder: int = 2

    def __post_init__(self) -> None:
        if not self.window_s > 0:
            raise ValueError(f"TemporalFilter.window_s must be positive, got {self.window_s}")
        if self.polyorder < 0:
            raise ValueError(f"TemporalFilter.polyorder must be >= 0, got {self.polyorder}")

    def window(self, fps: float) -> int:
        """Window length in frames at ``fps`` (odd, >= 3)."""
        n = max(3, int(round(self.window_s * fps)))
        return n if n % 2 else n + 1

    def apply(self, values: np.ndarray, mask: np.ndarray, fps: float) -> np.ndarray:
        """Smooth ``values`` (shape (f, ...)) over each run where ``mask`` is True.

        Frames outside the mask are returned unchanged.
        """
        return smooth_runs(values, mask, window=self.window(fps), polyorder=self.polyorder)


def smooth_runs(values: np.ndarray, mask: np.ndarray, *, window: int, polyorder: int) -> np.ndarray:
    """Savitzky-Golay smoothing of ``values`` along axis 0 within each True run of ``mask``.

    Each run is smoothed on its own (``scipy.signal.savgol_filter``, computed in
    float64, ``mode="interp"``: the first and last ``window // 2`` samples take
    the polynomial fitted to the first or last window, so nothing from outside
    the run leaks in).
    """
    out = np.array(values, dtype=np.result_type(values, np.float32), copy=True)
    for a, b in runs(mask):
        n = b - a
        w = min(window, n if n % 2 else n - 1)
        if w <= polyorder or w < 3:
            continue
        out[a:b] = savgol_filter(np.asarray(out[a:b], np.float64), w, polyorder, axis=0, mode="interp")
    return out
