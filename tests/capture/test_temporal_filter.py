import numpy as np
import pytest
from scipy.signal import savgol_filter

from vdub_studio.capture.temporal import (
    TemporalFilter, interpolate_gaps, runs, short_gaps, smooth_runs,
)


def test_runs_and_short_gaps():
    valid = np.array([0, 1, 1, 0, 0, 1, 0, 0, 0, 0, 1, 0], bool)
    assert runs(valid) == [(1, 3), (5, 6), (10, 11)]
    # leading (0) and trailing (11) gaps never count; the 4-frame gap is too long for 2
    assert short_gaps(valid, 2) == [(3, 5)]
    assert short_gaps(valid, 4) == [(3, 5), (6, 10)]
    assert short_gaps(valid, 0) == []


def test_interpolation_is_linear_and_leaves_the_rest():
    v = np.array([[0.0, 10], [np.nan, np.nan], [np.nan, np.nan], [3.0, 40], [5.0, 5.0]])
    out = interpolate_gaps(v, [(1, 3)])
    np.testing.assert_allclose(out, [[0, 10], [1, 20], [2, 30], [3, 40], [5, 5]])
    assert np.isnan(v[1]).all()  # input untouched


def test_runs_are_smoothed_apart():
    x = np.random.default_rng(0).normal(size=(31, 4, 3))
    mask = np.ones(31, bool)
    mask[12] = False
    out = smooth_runs(x, mask, window=5, polyorder=2)
    np.testing.assert_allclose(out[:12], savgol_filter(x[:12], 5, 2, axis=0, mode="interp"), atol=1e-12)
    np.testing.assert_allclose(out[13:], savgol_filter(x[13:], 5, 2, axis=0, mode="interp"), atol=1e-12)
    np.testing.assert_array_equal(out[12], x[12])


def test_filter_has_zero_lag_on_a_ramp():
    t = np.arange(50, dtype=float)
    ramp = 3.0 * t - 7.0
    out = TemporalFilter(window_s=0.4, polyorder=2).apply(ramp, np.ones(50, bool), fps=25)
    np.testing.assert_allclose(out, ramp, atol=1e-9)  # also at both ends


def test_filter_keeps_a_step_centred():
    step = np.r_[np.zeros(20), np.ones(20)]
    out = smooth_runs(step, np.ones(40, bool), window=7, polyorder=2)
    # antisymmetric about the step: no shift in either direction
    np.testing.assert_allclose(out[:20] + out[::-1][:20], 1.0, atol=1e-12)
    assert out[19] < 0.5 < out[20]


def test_filter_does_not_shift_a_sine():
    t = np.arange(200)
    x = np.sin(2 * np.pi * t / 25.0) + 0.2 * np.random.default_rng(1).normal(size=200)
    out = smooth_runs(x, np.ones(200, bool), window=7, polyorder=2)
    clean = np.sin(2 * np.pi * t / 25.0)
    lags = range(-3, 4)
    corr = [np.dot(np.roll(out, k)[10:-10], clean[10:-10]) for k in lags]
    assert list(lags)[int(np.argmax(corr))] == 0
    assert np.abs(out - clean).mean() < np.abs(x - clean).mean()


def test_filter_works_per_run_and_skips_masked_frames():
    x = np.r_[np.arange(10.0), [99.0, -99.0], np.arange(10.0) ** 2]
    mask = np.ones(22, bool)
    mask[10:12] = False
    out = smooth_runs(x, mask, window=5, polyorder=2)
    np.testing.assert_allclose(out[:10], np.arange(10.0), atol=1e-9)
    np.testing.assert_allclose(out[12:], np.arange(10.0) ** 2, atol=1e-9)  # quadratic passes
    assert out[10] == 99.0 and out[11] == -99.0


def test_filter_window_and_validation():
    assert TemporalFilter(window_s=0.2).window(25) == 5
    assert TemporalFilter(window_s=0.01).window(25) == 3
    assert TemporalFilter(window_s=0.2).window(60) == 13
    with pytest.raises(ValueError, match="window_s"):
        TemporalFilter(window_s=0)
