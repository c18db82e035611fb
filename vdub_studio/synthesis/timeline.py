"""Mapping the dubber's clip onto the target timeline (docs/method.md section 3).

Convention: ``offset_s`` is where the dubber's time 0 falls on the target
timeline, ``target_time = dubber_time + offset_s``. A positive offset delays the
dubber. Frame ``t`` of a clip at ``fps`` starts at ``t / fps`` (as in
:class:`~vdub_studio.core.timebase.Timebase`); curves are sampled at frame start
times and linearly interpolated in time when the frame rates differ.

Length policies where the dubber does not cover a target frame:

``"pad_actor"``
    coverage is False there, so the transfer keeps the actor's own motion.
``"hold"``
    the dubber's first/last value is held and coverage is True everywhere.
``"trim"``
    as ``"pad_actor"``, and the caller restricts the shot to
    :func:`usable_range` of the coverage mask.

The offset is estimated from the two voice-activity envelopes
(:func:`estimate_offset`): frame energy in dB, mapped between each track's own
noise floor and speech level to a soft activity in [0, 1], smoothed, and
cross-correlated (normalised over the overlap) within ``+- max_offset_s``.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import gaussian_filter1d
from scipy.signal import correlate

from vdub_studio.core.errors import SpeechError
from vdub_studio.core.events import LipEvent

POLICIES = ("pad_actor", "trim", "hold")


@dataclass(frozen=True)
class OffsetEstimate:
    """An estimated dubber offset.

    Attributes
    ----------
    seconds : float
        ``target_time = dubber_time + seconds``.
    confidence : float
        Normalised correlation of the aligned envelopes, in [0, 1], times the
        margin over the best correlation away from the peak (0 = no evidence,
        also when the best lag sits on the search bound ``max_offset_s``).
    """

    seconds: float
    confidence: float


def _mono(x: np.ndarray, what: str) -> np.ndarray:
    a = np.asarray(x, dtype=np.float64)
    if a.ndim == 2:
        a = a.mean(axis=1) if a.shape[1] <= 8 else a.mean(axis=0)
    if a.ndim != 1:
        raise ValueError(f"{what} must be 1-D (samples) or 2-D (samples, channels), got shape {np.shape(x)}")
    return a


def voice_activity(audio: np.ndarray, rate: float, *, hop_s: float = 0.01, window_s: float = 0.025,
                   smooth_s: float = 0.03) -> np.ndarray:
    """Soft voice-activity envelope in [0, 1], one value per ``hop_s``.

    Frame energy in dB is mapped linearly from the track's noise floor (10th
    percentile) to its speech level (95th percentile), clipped, and smoothed
    with a Gaussian of ``smooth_s``.

    Parameters
    ----------
    audio : ndarray, shape (samples,) or (samples, channels)
    rate : float
        Sample rate in Hz.

    Returns
    -------
    ndarray, shape (frames,)

    Raises
    ------
    SpeechError
        If the audio is empty or silent.
    """
    a = _mono(audio, "audio")
    hop = max(int(round(hop_s * rate)), 1)
    win = max(int(round(window_s * rate)), hop)
    if len(a) < win:
        raise SpeechError(f"the audio is too short ({len(a)} samples) to find voice activity")
    n = 1 + (len(a) - win) // hop
    c = np.concatenate([[0.0], np.cumsum(a * a)])
    starts = np.arange(n) * hop
    energy = (c[starts + win] - c[starts]) / win
    if not np.any(energy > 1e-12):
        raise SpeechError("the audio is silent, so no voice activity can be found in it")
    db = 10.0 * np.log10(energy + 1e-12)
    floor, level = np.percentile(db, 10), np.percentile(db, 95)
    if level - floor < 3.0:
        env = np.zeros(n)
    else:
        env = np.clip((db - floor) / (level - floor), 0.0, 1.0)
    sig = smooth_s / hop_s
    if sig > 0:
        env = gaussian_filter1d(env, sig, mode="nearest", truncate=3.0)
    return env


def _normalised_xcorr(x: np.ndarray, y: np.ndarray, max_lag: int, min_overlap: int) -> tuple[np.ndarray, np.ndarray]:
    """Pearson correlation of ``x[t]`` with ``y[t - lag]`` over their overlap, for each lag.

    The overlap sums of ``x y`` come from one ``scipy.signal.correlate``, those
    of ``x``, ``x^2``, ``y`` and ``y^2`` from cumulative sums; lags whose overlap
    is shorter than ``min_overlap`` get -1.
    """
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    nx, ny = len(x), len(y)
    lags = np.arange(-max_lag, max_lag + 1)
    t0 = np.maximum(0, lags)                       # x index t pairs with y index t - lag
    t1 = np.minimum(nx, ny + lags)
    n = t1 - t0
    ok = n >= max(min_overlap, 1)
    t0, t1 = np.where(ok, t0, 0), np.where(ok, t1, 0)
    cx, cxx = np.r_[0.0, np.cumsum(x)], np.r_[0.0, np.cumsum(x * x)]
    cy, cyy = np.r_[0.0, np.cumsum(y)], np.r_[0.0, np.cumsum(y * y)]
    sx, sxx = cx[t1] - cx[t0], cxx[t1] - cxx[t0]
    sy, syy = cy[t1 - lags * ok] - cy[t0 - lags * ok], cyy[t1 - lags * ok] - cyy[t0 - lags * ok]
    full = correlate(x, y, mode="full", method="auto")   # full[k] = sum_t x[t] y[t - (k - ny + 1)]
    k = lags + ny - 1
    sxy = np.where((k >= 0) & (k < len(full)), full[np.clip(k, 0, len(full) - 1)], 0.0)
    m = np.maximum(n, 1)
    cov = sxy - sx * sy / m
    vx, vy = sxx - sx * sx / m, syy - sy * sy / m
    vx[vx <= 1e-9 * sxx] = 0.0                    # flat over the overlap, up to rounding
    vy[vy <= 1e-9 * syy] = 0.0
    den = np.sqrt(vx * vy)
    r = np.full(len(lags), -1.0)
    good = ok & (den > 1e-12)
    r[good] = cov[good] / den[good]
    return lags, r


def estimate_offset(
    target_audio: np.ndarray,
    dubber_audio: np.ndarray,
    rate: float,
    *,
    max_offset_s: float = 2.0,
    hop_s: float = 0.01,
) -> OffsetEstimate:
    """Estimate where the dubber's audio falls on the target timeline.

    Parameters
    ----------
    target_audio, dubber_audio : ndarray, shape (samples,) or (samples, channels)
        The target shot's audio and the dubber clip's (or the dubbed) audio, at
        the same sample rate.
    rate : float
        Sample rate in Hz.
    max_offset_s : float
        Largest offset searched, in seconds (either sign).
    hop_s : float
        Envelope resolution; the peak is refined to a fraction of it.

    Returns
    -------
    OffsetEstimate
        ``target_time = dubber_time + seconds``.

    Raises
    ------
    SpeechError
        If either track is empty or silent.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> bursts = np.repeat(rng.random(40) > 0.5, 1600) * rng.standard_normal(64000)
    >>> est = estimate_offset(bursts, bursts[3200:], 16000)
    >>> round(est.seconds, 2)
    0.2
    """
    if rate <= 0:
        raise ValueError(f"rate must be positive, got {rate}")
    x = voice_activity(target_audio, rate, hop_s=hop_s)
    y = voice_activity(dubber_audio, rate, hop_s=hop_s)
    if x.std() < 1e-6 or y.std() < 1e-6:
        return OffsetEstimate(0.0, 0.0)
    max_lag = int(round(max_offset_s / hop_s))
    min_overlap = max(int(0.5 / hop_s), min(len(x), len(y)) // 3)
    lags, r = _normalised_xcorr(x, y, max_lag, min_overlap)
    i = int(np.argmax(r))
    peak = r[i]
    if peak <= 0:
        return OffsetEstimate(0.0, 0.0)
    frac = 0.0
    if 0 < i < len(r) - 1 and r[i - 1] > -1 and r[i + 1] > -1:
        den = r[i - 1] - 2 * peak + r[i + 1]
        if den < 0:
            frac = float(np.clip(0.5 * (r[i - 1] - r[i + 1]) / den, -0.5, 0.5))
    away = np.abs(lags - lags[i]) > int(round(0.15 / hop_s))
    second = float(r[away].max()) if away.any() else -1.0
    margin = np.clip((peak - max(second, 0.0)) / peak * 2.0, 0.0, 1.0)
    conf = float(np.clip(peak, 0.0, 1.0) * margin)
    if i in (0, len(r) - 1):
        conf = 0.0    # the best lag sits on the search bound: not a real peak
    return OffsetEstimate(seconds=float((lags[i] + frac) * hop_s), confidence=conf)


def map_to_target(
    dubber_curves: np.ndarray,
    *,
    dubber_fps: float,
    target_fps: float,
    n_target: int,
    offset_s: float = 0.0,
    policy: str = "pad_actor",
    dubber_valid: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Resample dubber curves onto the target frames.

    Parameters
    ----------
    dubber_curves : ndarray, shape (n_dubber, k) or (n_dubber,)
    dubber_fps, target_fps : float
        Frame rates of the two clips.
    n_target : int
        Number of target frames.
    offset_s : float
        ``target_time = dubber_time + offset_s``.
    policy : {"pad_actor", "trim", "hold"}
        What the coverage mask says where the dubber does not reach (module
        docstring).
    dubber_valid : ndarray of bool, shape (n_dubber,), optional
        The dubber's usable frames; target frames interpolated from an unusable
        one are not covered (under every policy).

    Returns
    -------
    curves : ndarray, shape (n_target, k) (or (n_target,))
        Linearly interpolated in time; outside the dubber's range the nearest
        end value; unusable dubber frames (``dubber_valid`` False, e.g. NaN
        rows of a track without a face there) take the nearest usable value.
    coverage : ndarray of bool, shape (n_target,)
        Frames driven by the dubber.

    Examples
    --------
    >>> c, m = map_to_target(np.arange(4.0), dubber_fps=25, target_fps=50, n_target=8)
    >>> c.tolist()
    [0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.0]
    >>> m.tolist()
    [True, True, True, True, True, True, True, False]
    """
    if policy not in POLICIES:
        raise ValueError(f"policy must be one of {POLICIES}, got {policy!r}")
    if dubber_fps <= 0 or target_fps <= 0:
        raise ValueError(f"frame rates must be positive, got {dubber_fps} and {target_fps}")
    if n_target < 0:
        raise ValueError(f"n_target must be >= 0, got {n_target}")
    c = np.asarray(dubber_curves, dtype=np.float64)
    one_d = c.ndim == 1
    if one_d:
        c = c[:, None]
    if c.ndim != 2 or len(c) == 0:
        raise ValueError(f"dubber_curves must have shape (n_dubber, k) with n_dubber > 0, got {np.shape(dubber_curves)}")
    nd = len(c)
    valid = np.ones(nd, bool) if dubber_valid is None else np.asarray(dubber_valid, bool)
    if valid.shape != (nd,):
        raise ValueError(f"dubber_valid must have shape ({nd},), got {valid.shape}")
    if not valid.all() and valid.any():
        # Unusable frames take their nearest usable neighbour's value (they are not covered).
        good = np.flatnonzero(valid)
        j = np.clip(np.searchsorted(good, np.arange(nd)), 1, len(good) - 1) if len(good) > 1 else np.zeros(nd, int)
        if len(good) > 1:
            left, right = good[j - 1], good[j]
            j = np.where(np.abs(np.arange(nd) - left) <= np.abs(right - np.arange(nd)), left, right)
        else:
            j = np.full(nd, good[0])
        c = c[j]
    pos = (np.arange(n_target) / float(target_fps) - offset_s) * float(dubber_fps)
    eps = 1e-6
    inside = (pos >= -eps) & (pos <= nd - 1 + eps)
    p = np.clip(pos, 0.0, nd - 1)
    i0 = np.floor(p + eps).astype(np.intp).clip(0, nd - 1)
    i1 = np.minimum(i0 + 1, nd - 1)
    w = np.clip(p - i0, 0.0, 1.0)[:, None]
    out = (1.0 - w) * c[i0] + w * c[i1]
    ok = valid[i0] & (valid[i1] | (w[:, 0] < eps))
    coverage = ok & (np.ones(n_target, bool) if policy == "hold" else inside)
    return (out[:, 0] if one_d else out), coverage


def usable_range(coverage: np.ndarray) -> tuple[int, int]:
    """``(first, stop)`` of the longest run of covered frames (``(0, 0)`` if none)."""
    cov = np.asarray(coverage, bool)
    best = (0, 0)
    start = None
    for t, c in enumerate(np.append(cov, False)):
        if c and start is None:
            start = t
        elif not c and start is not None:
            if t - start > best[1] - best[0]:
                best = (start, t)
            start = None
    return best


def shift_events(events: Iterable[LipEvent], offset_s: float, *, duration: float | None = None) -> list[LipEvent]:
    """Move events from the dubber's clock onto the target timeline.

    Events are shifted by ``offset_s``; with ``duration`` (the target's length in
    seconds) they are clipped to ``[0, duration]`` and dropped when nothing is
    left. Ids are kept.
    """
    out = []
    for e in events:
        s, t = e.start + offset_s, e.end + offset_s
        if duration is not None:
            s, t = max(s, 0.0), min(t, duration)
        if t > s:
            out.append(e.with_(start=s, end=t))
    return out
