"""Dubber-to-target timeline: offset from voice activity, resampling, length policies, events."""

from __future__ import annotations

import numpy as np
import pytest

from vdub_studio.core.errors import SpeechError
from vdub_studio.core.events import LipEvent
from vdub_studio.synthesis.timeline import (
    estimate_offset, map_to_target, shift_events, usable_range, voice_activity,
)

RATE = 16000


def speech_like(rng, seconds, lead=0.5):
    """Syllable-rate bursts of noise (3-6 Hz) with pauses, over a faint noise floor."""
    n = int(seconds * RATE)
    t = np.arange(n) / RATE
    env = np.zeros(n)
    pos = lead
    while pos < seconds - 0.3:
        dur = rng.uniform(0.08, 0.3)
        m = (t >= pos) & (t < pos + dur)
        env[m] = np.sin(np.pi * (t[m] - pos) / dur) * rng.uniform(0.4, 1.0)
        pos += dur + (rng.uniform(0.3, 0.7) if rng.random() < 0.25 else rng.uniform(0.02, 0.1))
    return env * rng.standard_normal(n) + 1e-3 * rng.standard_normal(n), env


@pytest.mark.parametrize("shift", [0.37, -0.52, 0.0])
def test_offset_recovers_a_known_shift(rng, shift):
    target, env = speech_like(rng, 6.0, lead=1.0)
    # The dubber says the same thing, another voice (new noise) at another level, shifted.
    k = int(round(abs(shift) * RATE))
    voice = 0.5 * env * rng.standard_normal(len(env)) + 1e-3 * rng.standard_normal(len(env))
    if shift >= 0:   # dubber time 0 falls at target time +shift: drop the dubber's first k samples
        dubber = voice[k:]
    else:            # the dubber starts earlier on its own clock: prepend k samples of silence
        dubber = np.concatenate([1e-3 * rng.standard_normal(k), voice])
    est = estimate_offset(target, dubber, RATE)
    assert est.seconds == pytest.approx(shift, abs=0.011)
    assert est.confidence > 0.5


def test_offset_confidence_is_low_for_unrelated_tracks(rng):
    a, _ = speech_like(rng, 6.0)
    b, _ = speech_like(np.random.default_rng(99), 6.0)
    related, _ = speech_like(np.random.default_rng(5), 6.0)
    unrelated = estimate_offset(a, b, RATE)
    same = estimate_offset(related, related, RATE)
    assert unrelated.confidence < same.confidence
    assert same.seconds == pytest.approx(0.0, abs=1e-9)


def test_silent_audio_is_a_clear_error(rng):
    speech, _ = speech_like(rng, 2.0)
    with pytest.raises(SpeechError, match="silent"):
        estimate_offset(speech, np.zeros(RATE * 2), RATE)
    with pytest.raises(SpeechError, match="too short"):
        voice_activity(np.zeros(10), RATE)


def test_voice_activity_follows_the_envelope(rng):
    speech, env = speech_like(rng, 4.0)
    va = voice_activity(speech, RATE)
    hop = RATE // 100
    env_frames = env[: len(va) * hop].reshape(len(va), hop).max(axis=1)
    assert va.min() >= 0 and va.max() <= 1
    assert np.corrcoef(va, env_frames > 0.05)[0, 1] > 0.7


def test_same_rate_integer_offset_is_an_exact_shift():
    d = np.arange(10.0)[:, None] * [1.0, -1.0]
    c, cov = map_to_target(d, dubber_fps=25, target_fps=25, n_target=12, offset_s=2 / 25)
    np.testing.assert_allclose(c[2:12, 0], np.arange(10.0))
    assert cov.tolist() == [False, False] + [True] * 10
    np.testing.assert_allclose(c[:2, 0], 0.0)   # nearest end value where uncovered


def test_resampling_between_frame_rates_is_linear_in_time():
    # A curve linear in time is reproduced exactly at any rate: 25 fps -> 30000/1001 fps.
    fps_d, fps_t = 25.0, 30000 / 1001
    t_d = np.arange(50) / fps_d
    d = np.stack([2.0 * t_d + 1.0, np.sin(t_d)], axis=1)
    c, cov = map_to_target(d, dubber_fps=fps_d, target_fps=fps_t, n_target=60, offset_s=0.1)
    t_t = np.arange(60) / fps_t
    src = t_t - 0.1
    ok = (src >= 0) & (src <= t_d[-1])
    assert cov.tolist() == ok.tolist()
    np.testing.assert_allclose(c[ok, 0], 2.0 * src[ok] + 1.0, atol=1e-12)
    np.testing.assert_allclose(c[ok, 1], np.sin(src[ok]), atol=2e-3)


def test_length_policies():
    d = np.linspace(0.0, 1.0, 20)
    pad, cov_pad = map_to_target(d, dubber_fps=25, target_fps=25, n_target=30, offset_s=0.2)
    hold, cov_hold = map_to_target(d, dubber_fps=25, target_fps=25, n_target=30, offset_s=0.2, policy="hold")
    trim, cov_trim = map_to_target(d, dubber_fps=25, target_fps=25, n_target=30, offset_s=0.2, policy="trim")
    assert cov_pad.sum() == 20 and cov_pad[5:25].all()
    assert cov_hold.all()
    np.testing.assert_allclose(hold[25:], 1.0)
    np.testing.assert_allclose(hold[:5], 0.0)
    np.testing.assert_array_equal(pad, hold)
    assert usable_range(cov_trim) == (5, 25)
    np.testing.assert_allclose(trim[5:25], d)
    with pytest.raises(ValueError, match="policy"):
        map_to_target(d, dubber_fps=25, target_fps=25, n_target=30, policy="stretch")


def test_invalid_dubber_frames_are_not_covered():
    d = np.arange(10.0)
    valid = np.ones(10, bool)
    valid[4] = False
    _, cov = map_to_target(d, dubber_fps=10, target_fps=20, n_target=20, dubber_valid=valid)
    # Target frames 7..9 interpolate from dubber frame 4 (positions 3.5, 4.0, 4.5).
    assert not cov[7:10].any()
    assert cov[:7].all() and cov[10:19].all()
    _, cov_hold = map_to_target(d, dubber_fps=10, target_fps=20, n_target=20, dubber_valid=valid, policy="hold")
    assert not cov_hold[7:10].any() and cov_hold[19]


def test_usable_range_takes_the_longest_run():
    assert usable_range(np.array([1, 1, 0, 1, 1, 1, 0], bool)) == (3, 6)
    assert usable_range(np.zeros(4, bool)) == (0, 0)


def test_events_move_by_the_offset_in_seconds():
    evs = [LipEvent(0.1, 0.2, label="b"), LipEvent(1.0, 1.2), LipEvent(2.9, 3.1)]
    out = shift_events(evs, 0.5, duration=3.2)
    assert [(round(e.start, 6), round(e.end, 6)) for e in out] == [(0.6, 0.7), (1.5, 1.7)]
    assert out[0].id == evs[0].id and out[0].label == "b"
    early = shift_events(evs, -0.15, duration=3.2)
    assert (round(early[0].start, 6), round(early[0].end, 6)) == (0.0, 0.05)


def test_unusable_dubber_frames_give_finite_curves():
    d = np.arange(10.0)
    d[3:5] = np.nan
    valid = np.isfinite(d)
    c, cov = map_to_target(d, dubber_fps=25, target_fps=25, n_target=10, dubber_valid=valid)
    assert np.isfinite(c).all()
    assert c[3] == 2.0 and c[4] == 5.0
    assert cov.tolist() == [True, True, True, False, False, True, True, True, True, True]


def test_offset_on_the_search_bound_has_no_confidence(rng):
    def burst(total, a, b):
        t = np.arange(int(total * RATE)) / RATE
        return np.where((t >= a) & (t < b), 1.0, 0.0) * rng.standard_normal(len(t)) + 1e-3 * rng.standard_normal(len(t))
    target, dubber = burst(8.0, 2.0, 5.0), burst(8.0, 0.5, 3.5)      # true offset +1.5 s
    assert estimate_offset(target, dubber, RATE, max_offset_s=2.0).seconds == pytest.approx(1.5, abs=0.011)
    bounded = estimate_offset(target, dubber, RATE, max_offset_s=1.0)
    assert bounded.seconds == pytest.approx(1.0, abs=0.011)
    assert bounded.confidence == 0.0


def test_lag_search_is_pearson_over_each_overlap(rng):
    from vdub_studio.synthesis.timeline import _normalised_xcorr

    x, y = rng.random(120), rng.random(90)
    y[40:] = 0.5                                           # flat over some overlaps: no correlation there
    lags, r = _normalised_xcorr(x, y, 60, 20)
    for lag, got in zip(lags, r):
        t0, t1 = max(0, lag), min(len(x), len(y) + lag)
        xs, ys = x[t0:t1], y[t0 - lag:t1 - lag]
        if t1 - t0 < 20 or np.std(ys) < 1e-9:
            assert got == -1.0
        else:
            assert got == pytest.approx(np.corrcoef(xs, ys)[0, 1], abs=1e-9)
