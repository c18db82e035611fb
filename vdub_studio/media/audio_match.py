"""Finding where a recording sits inside a longer one, to the sample, by cross-correlating waveforms.

A dub stem is conformed to the picture; the dubber's take was recorded on its
own. The take's audio is in the stem (mixed, perhaps, with music and effects),
so the take's place on the picture's timeline is the lag at which the two
waveforms agree best (docs/architecture.md, "Timing"). :func:`match_audio`
computes, for every lag, the correlation of the two signals over their overlap
normalised by the energy of both overlapped parts (a number in [-1, 1] that is
1 when the overlap is the same waveform up to a gain), with SciPy's FFT
correlation, and returns the best lag with that figure as its confidence.

Long signals are first matched at a low rate (anti-alias filtered with
:func:`scipy.signal.resample_poly`), then the lag is refined at the full rate in
a window of a few coarse samples around the coarse peak, so an hour-long stem
costs one FFT at a few kHz plus a short one at the full rate.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Above this many samples (stem + take) the search starts at a lower rate.
COARSE_ABOVE = 1 << 22
#: Rate of the coarse search (Hz); enough for the envelope and the low formants of speech.
COARSE_RATE = 4000
#: A second peak must lie at least this far from the best one to count as another place.
SEPARATION_S = 0.1


@dataclass(frozen=True)
class AudioMatch:
    """Where a take sits in a stem.

    Attributes
    ----------
    lag : int
        The stem sample at which the take's sample 0 sits (negative: the take
        starts before the stem).
    rate : int
        The sample rate both were compared at (the stem's).
    confidence : float
        Normalised correlation at ``lag`` over the overlap, in [-1, 1].
    runner_up : float
        The best normalised correlation at least :data:`SEPARATION_S` from
        ``lag``: close to ``confidence`` means the take fits two places.
    overlap : int
        Samples of the take that lie over the stem at ``lag``.
    """

    lag: int
    rate: int
    confidence: float
    runner_up: float
    overlap: int

    @property
    def seconds(self) -> float:
        """``lag`` in seconds."""
        return self.lag / float(self.rate)


def _ncc(stem: np.ndarray, take: np.ndarray, lag_lo: int, lag_hi: int, min_overlap: int) -> tuple[np.ndarray, np.ndarray]:
    """Lags in ``[lag_lo, lag_hi]`` and the normalised correlation at each (-inf where the overlap is short)."""
    from scipy.signal import correlate

    n, m = len(stem), len(take)
    s0, s1 = max(lag_lo, 0), min(lag_hi + m, n)
    seg = stem[s0:s1]
    # every overlap of a lag in [lag_lo, lag_hi] lies inside seg, so its dot products are complete
    c = correlate(seg, take, mode="full", method="fft")
    lags = np.arange(len(c)) + s0 - (m - 1)
    keep = (lags >= lag_lo) & (lags <= lag_hi)
    lags, c = lags[keep], c[keep]
    cs_seg = np.concatenate([[0.0], np.cumsum(seg * seg)])
    cs_take = np.concatenate([[0.0], np.cumsum(take * take)])
    a0, a1 = np.maximum(lags, 0), np.minimum(lags + m, n)          # the overlap in the stem
    b0, b1 = a0 - lags, a1 - lags                                   # ... and in the take
    e_seg = cs_seg[a1 - s0] - cs_seg[a0 - s0]
    e_take = cs_take[b1] - cs_take[b0]
    floor = 1e-12 * max(len(take), 1)
    ncc = c / np.sqrt(np.maximum(e_seg, floor) * np.maximum(e_take, floor))
    ncc[(a1 - a0) < min_overlap] = -np.inf
    return lags, ncc


def _best(lags: np.ndarray, ncc: np.ndarray, separation: int) -> tuple[int, float, float]:
    i = int(np.argmax(ncc))
    far = np.abs(lags - lags[i]) >= separation
    runner = float(np.max(ncc[far], initial=-np.inf))
    return int(lags[i]), float(ncc[i]), runner if np.isfinite(runner) else 0.0


def match_audio(take: np.ndarray, stem: np.ndarray, rate: int, *, min_overlap: int | None = None) -> AudioMatch:
    """Find the stem sample at which ``take`` fits best.

    Parameters
    ----------
    take, stem : ndarray, shape (n,)
        Mono samples at the same ``rate``.
    rate : int
        Their sample rate.
    min_overlap : int, optional
        Fewest samples of the take that must lie over the stem at a candidate
        lag; default half the shorter of the two.

    Returns
    -------
    AudioMatch

    Raises
    ------
    ValueError
        If either signal is empty or they do not share a rate.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> take = rng.standard_normal(4000)
    >>> stem = np.concatenate([np.zeros(1234), take, np.zeros(500)]) + 0.1 * rng.standard_normal(5734)
    >>> m = match_audio(take, stem, 16000)
    >>> m.lag, m.confidence > 0.99
    (1234, True)
    """
    take = np.asarray(take, dtype=np.float64).ravel()
    stem = np.asarray(stem, dtype=np.float64).ravel()
    if take.size == 0 or stem.size == 0:
        raise ValueError("both signals need samples")
    rate = int(rate)
    take = take - take.mean()
    stem = stem - stem.mean()
    n, m = len(stem), len(take)
    need = max(int(min_overlap if min_overlap is not None else 0.5 * min(n, m)), 1)
    need = min(need, n, m)
    separation = max(int(round(SEPARATION_S * rate)), 1)
    q = int(np.ceil(rate / COARSE_RATE))
    if n + m <= COARSE_ABOVE or q < 2:
        lags, ncc = _ncc(stem, take, -(m - 1), n - 1, need)
        lag, conf, runner = _best(lags, ncc, separation)
    else:
        from scipy.signal import resample_poly

        cs, ct = resample_poly(stem, 1, q), resample_poly(take, 1, q)
        lags, ncc = _ncc(cs, ct, -(len(ct) - 1), len(cs) - 1, max(need // q, 1))
        coarse, _, runner = _best(lags, ncc, max(separation // q, 1))
        lo, hi = max(coarse * q - 4 * q, -(m - 1)), min(coarse * q + 4 * q, n - 1)
        lags, ncc = _ncc(stem, take, lo, hi, need)
        lag, conf, _ = _best(lags, ncc, separation)
    overlap = min(lag + m, n) - max(lag, 0)
    return AudioMatch(lag=lag, rate=rate, confidence=conf, runner_up=runner, overlap=int(overlap))
