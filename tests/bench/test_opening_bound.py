"""The opening bound of ``bench audio-driven``: stem features, context, held-out ridge."""

import numpy as np
import pytest
from scipy.signal import lfilter

from vdub_studio.bench.opening_bound import (ENVELOPE_COLUMN, held_out_correlation, opening_bounds, stem_features,
                                            with_context)

RATE = 16000
FPS = 25.0


def _vowel(f1: float, f2: float, seconds: float, f0: float = 120.0) -> np.ndarray:
    """A synthetic vowel: a 120 Hz pulse train through three formant resonators (source-filter)."""
    n = int(seconds * RATE)
    x = np.zeros(n)
    x[:: int(RATE / f0)] = 1.0
    for f, bw in ((f1, 80.0), (f2, 100.0), (2800.0, 150.0)):
        r = np.exp(-np.pi * bw / RATE)
        x = lfilter([1.0 - r], [1.0, -2.0 * r * np.cos(2 * np.pi * f / RATE), r * r], x)
    return 0.3 * x / np.abs(x).max()


def _sequence():
    """silence, /a/ (F1 750, F2 1200), silence, /i/ (F1 280, F2 2300), silence: 0.4 s each."""
    gap = np.zeros(int(0.4 * RATE))
    return np.concatenate([gap, _vowel(750, 1200, 0.4), gap, _vowel(280, 2300, 0.4), gap])


def test_stem_features_see_speech_and_f1_of_an_open_vowel_above_a_close_one():
    x = _sequence()
    n = int(len(x) / RATE * FPS)
    f = stem_features(x, RATE, n, FPS)
    assert f.shape == (n, 18) and np.isfinite(f).all()
    a, i = slice(13, 17), slice(33, 37)                          # frames well inside /a/ and /i/
    quiet = np.r_[0:8, 23:28, 43:n]
    loud = f[:, 13]
    assert f[a, ENVELOPE_COLUMN].min() > f[quiet, ENVELOPE_COLUMN].max()
    assert loud[a].min() > loud[quiet].max() and loud[i].min() > loud[quiet].max()
    f1, f2, voiced = f[:, 15], f[:, 16], f[:, 17]
    assert f1[a].mean() > f1[i].mean() + 1.0                     # /a/ opens: F1 higher (z-scored)
    assert f2[i].mean() > f2[a].mean() + 1.0                     # /i/ is front: F2 higher
    assert voiced[a].min() > voiced[quiet].max()


def test_with_context_is_causal_without_future_frames():
    x = np.arange(6.0)[:, None]
    c = with_context(x, 2, 0)
    assert c.shape == (6, 3)
    assert (c <= x).all()                                         # no frame sees its future
    np.testing.assert_array_equal(with_context(x, 1, 1)[2], [1.0, 2.0, 3.0])


def test_held_out_correlation_finds_a_lagged_map_and_not_noise():
    rng = np.random.default_rng(4)
    feats = rng.normal(size=(200, 4))
    target = np.r_[0.0, feats[:-1, 2]] + 0.2 * rng.normal(size=200)   # feature 2 one frame earlier
    r_frame, _ = held_out_correlation(with_context(feats, 0, 0), target)
    r_past, lam = held_out_correlation(with_context(feats, 1, 0), target)
    assert r_past > 0.9 > 0.3 > r_frame and lam > 0
    noise, _ = held_out_correlation(with_context(feats, 4, 4), rng.normal(size=200))
    assert noise < 0.3
    r, lam = held_out_correlation(feats[:10], target[:10])
    assert np.isnan(r) and np.isnan(lam)                          # too few frames for five blocks


def test_opening_bounds_of_an_opening_that_follows_the_loudness():
    x = _sequence()
    n = int(len(x) / RATE * FPS)
    from vdub_studio.synthesis.stem_acoustics import loudness

    opening = 0.3 * loudness(x, RATE, n, FPS)
    opening[5] = np.nan                                            # an untracked frame is left out
    b = opening_bounds(x, RATE, opening, FPS)
    assert b["open_corr_envelope"] > 0.8
    assert b["open_corr_acoustic_bound"] > 0.9
    assert np.isfinite(b["open_corr_acoustic_bound_causal"])
    assert b["open_corr_acoustic_bound_causal"] <= b["open_corr_acoustic_bound"] + 1e-12
    assert len(b["acoustic_bound_context"]) == 2
