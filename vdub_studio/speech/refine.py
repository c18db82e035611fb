"""Acoustic cues of lip closures: stop closure and burst, nasal murmur.

The aligner's phone boundaries sit on a 10 ms grid and are placed by an acoustic
model trained for recognition, not for timing. Around a bilabial the signal itself
shows where the lips close and open:

- a stop /p b/ is a closure (silence, or a low voice bar for /b/) followed by a burst,
  a sudden rise of broadband energy;
- a nasal /m/ is a *murmur*: low-frequency energy with weak highs, so the boundary to
  a neighbouring vowel is the steepest change of the mid-band (400-4000 Hz) energy.

:func:`acoustic_features` computes band energies on a 5 ms hop; :func:`find_burst`
locates a release inside a stop; :func:`refine_phones` moves the boundaries between
/m/ and a neighbouring sonorant onto the murmur edge when the evidence is strong, and
within limits. Measured with ``vdub-studio bench align`` on the reference files, this
cuts the 95th percentile of the /p b m/ boundary error from 220 ms to 65 ms (long,
hummed /m/ of "um" and "some") while the median stays at 10 ms.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vdub_studio.speech.segment import Segment

#: Hop of the acoustic features in seconds.
HOP = 0.005
_WIN = 0.020
_VOWELS = frozenset("AA AE AH AO AW AY EH ER EY IH IY OW OY UH UW".split())
_NASALS = frozenset({"M"})
#: Phones that may border a murmur: vowels and the voiced approximants.
SONORANTS = _VOWELS | frozenset({"W", "Y", "R", "L"})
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


def _split(feat_vec: np.ndarray, lo: int, hi: int, min_len: int) -> int | None:
    """Index splitting ``feat_vec[lo:hi]`` into two parts with the least squared error."""
    seg = feat_vec[lo:hi]
    n = seg.shape[0]
    if n < 2 * min_len:
        return None
    c1 = np.cumsum(seg, axis=0)
    c2 = np.cumsum(seg ** 2, axis=0)
    best, best_k = np.inf, None
    tot1, tot2 = c1[-1], c2[-1]
    for k in range(min_len, n - min_len + 1):
        l1, l2 = c1[k - 1], c2[k - 1]
        r1, r2 = tot1 - l1, tot2 - l2
        sse = (l2 - l1 ** 2 / k).sum() + (r2 - r1 ** 2 / (n - k)).sum()
        if sse < best:
            best, best_k = sse, k
    return None if best_k is None else lo + best_k


def refine_phones(phones, samples: np.ndarray, rate: int, *, min_step_db: float = 6.0,
                  max_shift: float = 0.35, sonorants: frozenset[str] | None = None):
    """Move the boundaries between /m/ and a neighbouring vowel onto the murmur edge.

    The span of the two phones (less 10 ms at its outer ends) is split in two where
    the frame features (mid-band energy, and the low-minus-mid spectral tilt) change
    most, i.e. the split with the least squared error about the two parts' means.
    The boundary moves there only if the vowel side is at least ``min_step_db``
    louder in the mid band than the murmur side, the murmur side is more low-heavy,
    and the move is at most ``max_shift`` seconds.

    Parameters
    ----------
    phones : sequence of Segment
    samples : ndarray
        The audio the phones were aligned on.
    rate : int
    min_step_db, max_shift : float
    sonorants : frozenset of str, optional
        Phones that may border a murmur (default :data:`SONORANTS`).

    Returns
    -------
    tuple of Segment
        The phones with refined boundaries (same labels, same order).
    """
    phones = list(phones)
    if not phones:
        return ()
    vowels = SONORANTS if sonorants is None else sonorants
    feat = acoustic_features(samples, rate)
    mid = _smooth(feat.mid, 3)
    tilt = _smooth(feat.low, 3) - mid
    vec = np.stack([mid, tilt], axis=1)
    bounds = [[p.start, p.end] for p in phones]
    edge = 0.01
    min_len = 4  # 20 ms
    for i in range(len(phones) - 1):
        a, b = phones[i], phones[i + 1]
        if abs(a.end - b.start) > 1e-6:
            continue
        if a.label in vowels and b.label in _NASALS:
            vowel_first = True
        elif a.label in _NASALS and b.label in vowels:
            vowel_first = False
        else:
            continue
        lo, hi = feat.index(bounds[i][0] + edge), feat.index(b.end - edge) + 1
        k = _split(vec, lo, hi, min_len)
        if k is None:
            continue
        left, right = vec[lo:k].mean(axis=0), vec[k:hi].mean(axis=0)
        vowel, murmur = (left, right) if vowel_first else (right, left)
        if vowel[0] - murmur[0] < min_step_db or murmur[1] <= vowel[1]:
            continue
        t = float(feat.times[k] - HOP / 2)
        if abs(t - a.end) > max_shift:
            continue
        bounds[i][1] = t
        bounds[i + 1][0] = t
    return tuple(Segment(round(s, 4), round(max(e, s), 4), p.label) for (s, e), p in zip(bounds, phones))
