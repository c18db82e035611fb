"""The dub stem's acoustics per video frame, and the jaw that follows them (docs/audio_driven.md).

JALI's jaw/lip split (Edwards et al. 2016): in audio-driven motion
(:mod:`vdub_studio.synthesis.audio_drive`) the lips come from the phones and
the jaw from the voice. This module holds the voice side: language-independent
acoustic features (:func:`acoustic_frames`), the frame loudness
(:func:`loudness`) and its syllable-rate envelope (:func:`syllable_envelope`),
and the two ways the jaw follows them (:func:`follow_loudness`,
:func:`jaw_from_loudness`). Pure: arrays in, arrays out.
"""

from __future__ import annotations

import numpy as np

from vdub_studio.core.performance import ARKIT_NAMES

_JAW = ARKIT_NAMES.index("jawOpen")


def acoustic_frames(samples: np.ndarray, rate: int, n_frames: int, fps: float) -> np.ndarray:
    """Language-independent acoustic features per video frame, shape (n_frames, 3).

    The features are the frame's loudness (dB of the total band energy), the
    high-minus-mid and the low-minus-mid band tilt (dB), each averaged over the
    frame and z-scored over the recording's loud frames (within 30 dB of its
    95th percentile), so that two speakers at different levels compare.

    Parameters
    ----------
    samples : ndarray, shape (m,)
        Mono audio; sample 0 is the start of frame 0.
    rate : int
    n_frames : int
    fps : float

    Returns
    -------
    ndarray, shape (n_frames, 3)
    """
    from vdub_studio.speech.refine import acoustic_features

    feat = acoustic_features(np.asarray(samples, dtype=np.float32).reshape(-1), int(rate))
    raw = np.stack([feat.total, feat.high - feat.mid, feat.low - feat.mid], axis=1)
    idx = np.clip((feat.times * fps).astype(np.int64), 0, max(n_frames - 1, 0))
    out = np.zeros((n_frames, 3))
    cnt = np.bincount(idx, minlength=n_frames)[:n_frames]
    for c in range(3):
        out[:, c] = np.bincount(idx, weights=raw[:, c], minlength=n_frames)[:n_frames]
    have = cnt > 0
    out[have] /= cnt[have, None]
    out[~have] = raw[-1] if raw.size else 0.0
    loud = out[:, 0] > np.percentile(out[:, 0], 95) - 30.0
    ref = out[loud] if loud.sum() >= 3 else out
    mu, sd = ref.mean(axis=0), ref.std(axis=0)
    return (out - mu) / np.where(sd > 1e-6, sd, 1.0)


def loudness(samples: np.ndarray, rate: int, n_frames: int, fps: float, *, range_db: float = 40.0) -> np.ndarray:
    """Speech loudness per video frame in [0, 1]: frame energy in dB mapped from the
    recording's 95th percentile minus ``range_db`` (0) to that percentile (1).

    Examples
    --------
    >>> x = np.concatenate([np.zeros(800), 0.5 * np.sin(np.arange(800) * 0.3)]).astype(np.float32)
    >>> l = loudness(x, 8000, 2, 10.0)
    >>> bool(l[0] < 0.1), bool(l[1] > 0.9)
    (True, True)
    """
    x = np.asarray(samples, dtype=np.float64).reshape(-1)
    edges = np.round(np.arange(n_frames + 1) * rate / float(fps)).astype(np.int64)
    e = np.zeros(n_frames)
    for t in range(n_frames):
        seg = x[edges[t]:min(edges[t + 1], x.size)]
        e[t] = 10.0 * np.log10(np.mean(seg ** 2) + 1e-10) if seg.size else -100.0
    top = np.percentile(e, 95) if n_frames else 0.0
    return np.clip((e - (top - range_db)) / range_db, 0.0, 1.0)


def follow_loudness(weights: np.ndarray, dub_loudness: np.ndarray, source_loudness: np.ndarray, *,
                    rest: np.ndarray, strength: float = 0.7, limits: tuple[float, float] = (0.5, 1.6),
                    column: int = _JAW) -> np.ndarray:
    """Scale the jaw opening by how much louder the dub is than the actor frame shown.

    JALI's split: the lips follow the phones (the chosen actor frames), the jaw
    follows the voice. The jaw's deviation from rest at frame ``t`` is scaled by
    ``((l_dub + 0.1) / (l_src + 0.1)) ** strength``, clipped to ``limits``, where
    ``l_src`` is the loudness of the actor's own audio at the frame shown.

    Parameters
    ----------
    weights : ndarray, shape (f, k)
        Chosen weights (not modified).
    dub_loudness, source_loudness : ndarray, shape (f,)
        :func:`loudness` of the dub at each frame, and of the actor's audio at the
        actor frame shown there (NaN where a fallback shape is shown: unscaled).
    rest : ndarray, shape (k,)
    strength : float
        0: the jaw as chosen; 1: proportional to the loudness ratio.
    limits : (float, float)
    column : int
        The jaw column (jawOpen).

    Returns
    -------
    ndarray, shape (f, k)

    Examples
    --------
    >>> w = np.full((2, 52), 0.2)
    >>> out = follow_loudness(w, np.array([0.9, 0.9]), np.array([0.9, 0.3]), rest=np.zeros(52))
    >>> float(out[0, 25]), bool(out[1, 25] > 0.2)
    (0.2, True)
    """
    out = np.array(weights, dtype=np.float64, copy=True)
    ratio = (np.asarray(dub_loudness, float) + 0.1) / (np.asarray(source_loudness, float) + 0.1)
    gain = np.clip(np.where(np.isfinite(ratio), ratio, 1.0) ** strength, *limits)
    r = float(np.asarray(rest, float)[column])
    out[:, column] = np.clip(r + gain * (out[:, column] - r), 0.0, 1.0)
    return out


def jaw_from_loudness(weights: np.ndarray, dub_loudness: np.ndarray, moving: np.ndarray, actor_jaw: np.ndarray, *,
                      amount: float = 0.25, column: int = _JAW) -> np.ndarray:
    """Blend the jaw of the moving frames toward the dub's loudness, mapped onto the actor's own jaw range.

    :func:`follow_loudness` scales the jaw of the chosen frame by a loudness
    ratio; this sets part of it from the loudness itself: the moving dub
    frames are ranked by loudness, and each takes the actor's jaw opening of
    the same rank (quantile) among the actor's frames; the jaw becomes
    ``(1 - amount)`` of the chosen one plus ``amount`` of that. Speaker
    independent (ranks, not levels), and the jaw never leaves the actor's range.

    Parameters
    ----------
    weights : ndarray, shape (f, k)
        Not modified.
    dub_loudness : ndarray, shape (f,)
        :func:`loudness` of the dub.
    moving : ndarray of bool, shape (f,)
        Frames to change (the dub's moving frames).
    actor_jaw : ndarray, shape (n,)
        The actor's jaw opening over the shot (non-finite values are ignored).
    amount : float
        0 keeps the chosen jaw; 1 takes the loudness rank alone.
    column : int
        The jaw column (jawOpen).

    Returns
    -------
    ndarray, shape (f, k)

    Examples
    --------
    >>> w = np.zeros((3, 52))
    >>> out = jaw_from_loudness(w, np.array([0.1, 0.9, 0.5]), np.ones(3, bool), np.array([0.0, 0.2, 0.4]), amount=1.0)
    >>> out[:, 25].round(2).tolist()
    [0.0, 0.4, 0.2]
    """
    out = np.array(weights, dtype=np.float64, copy=True)
    moving = np.asarray(moving, bool)
    jaw = np.asarray(actor_jaw, np.float64)
    jaw = jaw[np.isfinite(jaw)]
    if not (0.0 < amount and moving.sum() >= 2 and jaw.size):
        return out
    loud = np.asarray(dub_loudness, np.float64)[moving]
    rank = np.argsort(np.argsort(loud, kind="stable"), kind="stable") / float(moving.sum() - 1)
    target = np.quantile(jaw, rank)
    out[moving, column] = np.clip((1.0 - amount) * out[moving, column] + amount * target, 0.0, 1.0)
    return out


#: Standard deviation (s) of the Gaussian that turns the frame loudness into its syllable-rate envelope
#: (:func:`syllable_envelope`). Chosen on the GRID pair of ``vdub-studio bench audio-driven`` among 20, 40,
#: 60 and 80 ms and reported on the 512x512 pair as well (docs/benchmarks.md, audio-driven section).
SYLLABLE_SIGMA_S = 0.04


def syllable_envelope(values: np.ndarray, fps: float, *, sigma_s: float = SYLLABLE_SIGMA_S) -> np.ndarray:
    """A per-frame loudness low-passed to the rate of syllables (Gaussian of ``sigma_s`` seconds).

    The mouth follows the acoustic envelope at the syllable rate, not frame
    by frame: mouth area and the envelope are coherent at 2-7 Hz
    (Chandrasekaran et al. 2009, PLoS Comput Biol 5(7)). A Gaussian of
    ``sigma_s`` = 40 ms keeps 2 Hz at 0.88 of its amplitude, halves 4.7 Hz and
    keeps 13 % of 8 Hz, the frame-to-frame flutter of the loudness. The ends
    are extended with the edge values.

    Parameters
    ----------
    values : ndarray, shape (f,)
        Per-frame values (:func:`loudness`).
    fps : float
    sigma_s : float
        0 returns the values unchanged.

    Returns
    -------
    ndarray, shape (f,)

    Examples
    --------
    >>> x = np.zeros(9); x[4] = 1.0
    >>> e = syllable_envelope(x, 25.0)
    >>> bool(e[4] < 0.5), bool(e[3] > 0.2), round(float(e.sum()), 6)
    (True, True, 1.0)
    """
    from scipy.ndimage import gaussian_filter1d

    x = np.asarray(values, dtype=np.float64)
    if not fps > 0:
        raise ValueError(f"need fps > 0, got {fps}")
    if sigma_s <= 0 or x.size < 2:
        return x.copy()
    return gaussian_filter1d(x, sigma_s * float(fps), mode="nearest")
