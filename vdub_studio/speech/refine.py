"""Acoustic cues of lip closures: stop closure and burst, nasal murmur.

The aligner's phone boundaries sit on a 10 ms grid and are placed by an acoustic
model trained for recognition, not for timing. Around a bilabial the signal itself
shows where the lips close and open:

- a stop /p b/ is a closure (silence, or a low voice bar for /b/) followed by a burst,
  a sudden rise of broadband energy;
- a nasal /m/ is a *murmur*: low-frequency energy with weak highs, so the boundary to
  a neighbouring vowel is the steepest change of the mid-band (400-4000 Hz) energy.

:func:`acoustic_features` computes band energies on a 5 ms hop; :func:`find_burst`
locates a release inside a stop; :func:`refine_phones` moves nasal-vowel boundaries
onto the murmur edge when the evidence is strong, and within limits.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Hop of the acoustic features in seconds.
HOP = 0.005
_WIN = 0.020
_VOWELS = frozenset("AA AE AH AO AW AY EH ER EY IH IY OW OY UH UW".split())
_NASALS = frozenset({"M"})
_STOPS = frozenset({"P", "B"})


@dataclass(frozen=True)
class AcousticFeatures:
    """Band log-energies (dB) on a regular grid of ``HOP`` seconds.

    ``times[k]`` is the centre of frame ``k``.
    """

    times: np.ndarray
    total: np.ndarray
    low: np.ndarray   #: below 400 Hz (voicing, nasal murmur)
    mid: np.ndarray   #: 400-4000 Hz (vowel formants)
    high: np.ndarray  #: above 2000 Hz (bursts, frication)

    def index(self, t: float) -> int:
        """Frame index nearest to time ``t`` (clipped)."""
        return int(np.clip(round((t - self.times[0]) / HOP), 0, self.times.size - 1))


def acoustic_features(samples: np.ndarray, rate: int) -> AcousticFeatures:
    """Short-time band energies of a mono signal.

    Parameters
    ----------
    samples : ndarray, shape (n,)
        Mono audio.
    rate : int
        Sample rate in Hz.

    Returns
    -------
    AcousticFeatures
    """
    x = np.asarray(samples, dtype=np.float64)
    hop = max(1, int(round(HOP * rate)))
    win = int(round(_WIN * rate))
    nfft = 1 << int(np.ceil(np.log2(win)))
    pad = np.concatenate([np.zeros(win // 2), x, np.zeros(win)])
    n_frames = max(1, int(np.ceil(x.size / hop)))
    idx = np.arange(win)[None, :] + hop * np.arange(n_frames)[:, None]
    frames = pad[idx] * np.hanning(win)[None, :]
    spec = np.abs(np.fft.rfft(frames, nfft, axis=1)) ** 2
    freqs = np.fft.rfftfreq(nfft, 1.0 / rate)
    eps = 1e-10

    def band(lo, hi):
        sel = (freqs >= lo) & (freqs < hi)
        return 10.0 * np.log10(spec[:, sel].sum(axis=1) + eps)

    times = np.arange(n_frames) * hop / rate
    return AcousticFeatures(
        times=times, total=band(50, rate / 2), low=band(50, 400), mid=band(400, 4000),
        high=band(2000, rate / 2),
    )


def _smooth(a: np.ndarray, k: int = 3) -> np.ndarray:
    if a.size < k:
        return a
    return np.convolve(np.pad(a, k // 2, mode="edge"), np.ones(k) / k, mode="valid")


def find_burst(feat: AcousticFeatures, start: float, end: float, *, min_rise_db: float = 8.0) -> float | None:
    """Time of the release burst of a stop whose phone spans ``[start, end]``.

    The burst is the steepest rise of high-band energy inside the phone that follows a
    closure at least ``min_rise_db`` quieter; None when there is no clear burst.
    """
    a, b = feat.index(start), feat.index(end)
    if b - a < 3:
        return None
    high = _smooth(feat.high[a:b + 1], 3)
    rise = high[2:] - high[:-2]
    k = int(np.argmax(rise))
    closure_level = float(np.min(high[: k + 2]))
    if rise[k] < min_rise_db / 2 or float(np.max(high[k:])) - closure_level < min_rise_db:
        return None
    return float(feat.times[a + k + 1])


def _edge(curve: np.ndarray, lo: int, hi: int, sign: int) -> tuple[int, float]:
    """Index of the steepest rise (sign=+1) or fall (sign=-1) in ``curve[lo:hi]`` and its size."""
    seg = curve[lo:hi + 1]
    if seg.size < 3:
        return lo, 0.0
    d = sign * (seg[2:] - seg[:-2])
    k = int(np.argmax(d))
    return lo + k + 1, float(d[k])


def refine_phones(phones, samples: np.ndarray, rate: int, *, min_step_db: float = 6.0,
                  max_shift: float = 0.25):
    """Move nasal-vowel boundaries of /m/ onto the murmur edge.

    For each boundary between an /m/ and a vowel, the mid-band energy contour is
    searched for its steepest change (fall into the murmur, rise out of it) inside a
    window that reaches at most ``max_shift`` seconds, and never into the outer 30 ms of
    either phone. The boundary moves only if that change exceeds ``min_step_db``.

    Parameters
    ----------
    phones : sequence of Segment
    samples : ndarray
        The audio the phones were aligned on.
    rate : int
    min_step_db, max_shift : float

    Returns
    -------
    tuple of Segment
        The phones with refined boundaries (same labels, same order).
    """
    from vdub_studio.speech.align import Segment

    phones = list(phones)
    if not phones:
        return ()
    feat = acoustic_features(samples, rate)
    mid = _smooth(feat.mid, 3)
    bounds = [[p.start, p.end] for p in phones]
    keep = 0.03
    for i in range(len(phones) - 1):
        a, b = phones[i], phones[i + 1]
        if abs(a.end - b.start) > 1e-6:
            continue
        if a.label in _VOWELS and b.label in _NASALS:
            sign = -1   # vowel -> murmur: mid band falls
        elif a.label in _NASALS and b.label in _VOWELS:
            sign = +1   # murmur -> vowel: mid band rises
        else:
            continue
        lo_t = max(bounds[i][0] + keep, a.end - max_shift)
        hi_t = min(b.end - keep, b.start + max_shift)
        if hi_t - lo_t < 2 * HOP:
            continue
        k, step = _edge(mid, feat.index(lo_t), feat.index(hi_t), sign)
        if step < min_step_db:
            continue
        t = float(feat.times[k])
        bounds[i][1] = t
        bounds[i + 1][0] = t
    return tuple(Segment(round(s, 4), round(max(e, s), 4), p.label) for (s, e), p in zip(bounds, phones))
