"""Which of several faces is speaking: mouth opening against the dialogue's loudness.

In a shot with several people, the face to dub is the one whose mouth moves
with the shot's own dialogue. :func:`choose_speaker` scores each face by the
Pearson correlation of its mouth-opening series with the loudness envelope of
the original audio (:func:`loudness_envelope`), both on the picture's frames
and both with their slow part removed (:data:`DETREND_FRAMES`), taking the best
over a small lag (the lips lead the sound they make) and returns the face with
the highest score. A still face scores 0; one that speaks other words scores
lower than the speaker (measured in docs/user_guide.md, "Several faces").

The functions are plain NumPy over per-face series. Following the faces of a
shot and choosing one is :func:`~vdub_studio.capture.speaker.speaking_face`,
which scores them with :func:`speaker_scores`: the shot's capture and the
reel's per-shot choice use the same score.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

#: Frames of lag tried each way between mouth and sound (0.08 s at 25 fps).
MAX_LAG_FRAMES = 2
#: Both series lose their moving average over this many frames (0.2 s at 25 fps) before they are compared:
#: what is left is the syllable rhythm. Without it, two people who talk over the same stretch (and pause
#: together) score alike; measured on the shared clips in docs/user_guide.md, "Several faces".
DETREND_FRAMES = 5
#: Fewest frames where both a face's opening and the envelope are known for it to be scored.
MIN_FRAMES = 8


class SpeakerChoice(NamedTuple):
    """The speaking face and every face's score (NaN: too few frames to tell)."""

    index: int
    scores: np.ndarray


def loudness_envelope(samples: np.ndarray, rate: int, *, fps: float, n_frames: int) -> np.ndarray:
    """Loudness per picture frame: the RMS level of the samples in each frame, in dB above the clip's floor.

    Parameters
    ----------
    samples : ndarray, shape (n,) or (n, channels)
        The audio, float, starting at the first frame.
    rate : int
        Sample rate in Hz.
    fps : float
        Picture frame rate.
    n_frames : int
        Frames of the picture; frames past the end of the audio are NaN.

    Returns
    -------
    ndarray, shape (n_frames,), float64
        ``20 log10(rms)`` minus its 5th percentile, clipped at 0 (silence ~ 0).

    Examples
    --------
    >>> rate = 1000; s = np.zeros(4000); s[1000:2000] = 0.5 * np.sin(np.arange(1000))
    >>> env = loudness_envelope(s, rate, fps=1, n_frames=4)
    >>> bool(env[1] > 40 and env[0] == 0 and env[2] == 0)
    True
    """
    x = np.asarray(samples, np.float64)
    if x.ndim == 2:
        x = x.mean(axis=1)
    if x.ndim != 1:
        raise ValueError(f"samples must be (n,) or (n, channels), got shape {np.shape(samples)}")
    if not (rate > 0 and fps > 0):
        raise ValueError(f"rate and fps must be positive, got {rate} and {fps}")
    n = int(n_frames)
    edges = np.round(np.arange(n + 1) * (rate / float(fps))).astype(np.int64)
    env = np.full(n, np.nan)
    csum = np.concatenate([[0.0], np.cumsum(x * x)])
    for t in range(n):
        a, b = edges[t], min(edges[t + 1], len(x))
        if b > a:
            env[t] = (csum[b] - csum[a]) / (b - a)
    known = np.isfinite(env)
    if not known.any():
        return env
    db = 10.0 * np.log10(np.maximum(env[known], 1e-12))
    env[known] = np.maximum(db - np.percentile(db, 5), 0.0)
    return env


def _corr(a: np.ndarray, b: np.ndarray) -> float:
    ok = np.isfinite(a) & np.isfinite(b)
    if ok.sum() < MIN_FRAMES:
        return float("nan")
    a, b = a[ok], b[ok]
    sa, sb = a.std(), b.std()
    if sa <= 1e-12 or sb <= 1e-12:
        return 0.0
    return float(np.mean((a - a.mean()) * (b - b.mean())) / (sa * sb))


def detrend(series: np.ndarray, frames: int = DETREND_FRAMES) -> np.ndarray:
    """``series`` minus its centred moving average over ``frames`` (NaN frames stay NaN and are skipped).

    Examples
    --------
    >>> detrend(np.array([1.0, 1.0, 4.0, 1.0, 1.0]), 3).round(2).tolist()
    [0.0, -1.0, 2.0, -1.0, 0.0]
    """
    from scipy.ndimage import uniform_filter1d

    x = np.asarray(series, np.float64).ravel()
    ok = np.isfinite(x)
    if int(frames) <= 1 or not ok.any():
        return x.copy()
    w = int(frames)
    num = uniform_filter1d(np.where(ok, x, 0.0), w, mode="nearest")
    den = uniform_filter1d(ok.astype(np.float64), w, mode="nearest")
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(ok, x - num / den, np.nan)


def speaker_scores(openings: Sequence[np.ndarray] | np.ndarray, envelope: np.ndarray, *,
                   max_lag: int = MAX_LAG_FRAMES, detrend_frames: int = DETREND_FRAMES) -> np.ndarray:
    """Each face's score: the best correlation of its opening with the envelope over lags ``-max_lag..max_lag``.

    Both are :func:`detrend`-ed over ``detrend_frames`` first (1: compared as
    they are). A positive lag compares the mouth at frame ``t`` with the sound
    at ``t + lag`` (the mouth opens before the sound). NaN frames are left out;
    a face known on fewer than :data:`MIN_FRAMES` frames scores NaN, a still mouth 0.
    """
    env = detrend(envelope, detrend_frames)
    out = []
    for op in openings:
        op = detrend(op, detrend_frames)
        m = min(len(op), len(env))
        best = float("nan")
        for lag in range(-int(max_lag), int(max_lag) + 1):
            if lag >= 0:
                c = _corr(op[:m - lag], env[lag:m])
            else:
                c = _corr(op[-lag:m], env[:m + lag])
            if np.isfinite(c) and not (c <= best):
                best = c
        out.append(best)
    return np.asarray(out, np.float64)


def choose_speaker(openings: Sequence[np.ndarray] | np.ndarray, envelope: np.ndarray, *,
                   max_lag: int = MAX_LAG_FRAMES, detrend_frames: int = DETREND_FRAMES) -> SpeakerChoice:
    """The face whose mouth opening follows the dialogue's loudness best.

    Parameters
    ----------
    openings : sequence of ndarray, each shape (f,)
        Per face, its mouth opening per frame (any unit that grows as the mouth
        opens, e.g. the inner-lip gap over the mouth width; NaN where the face
        is not seen).
    envelope : ndarray, shape (f,)
        The original dialogue's loudness per frame (:func:`loudness_envelope`).
    max_lag : int
        Frames of lag tried each way.
    detrend_frames : int
        Width of the moving average removed from both series (:func:`detrend`).

    Returns
    -------
    SpeakerChoice
        ``index`` of the best-scoring face (0 when no face can be scored) and
        ``scores`` of every face (:func:`speaker_scores`).

    Raises
    ------
    ValueError
        If no face is given.

    Examples
    --------
    >>> t = np.arange(100)
    >>> env = np.where((t // 10) % 2 == 0, 30.0, 0.0)
    >>> talker = np.where((t // 10) % 2 == 0, 0.3, 0.02)
    >>> other = np.where((t // 7) % 2 == 0, 0.3, 0.02)
    >>> choose_speaker([other, talker], env).index
    1
    """
    if len(openings) == 0:
        raise ValueError("choose_speaker needs at least one face")
    scores = speaker_scores(openings, envelope, max_lag=max_lag, detrend_frames=detrend_frames)
    if not np.isfinite(scores).any():
        return SpeakerChoice(0, scores)
    return SpeakerChoice(int(np.nanargmax(scores)), scores)

