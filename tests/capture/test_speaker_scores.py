import numpy as np
import pytest

from vdub_studio.capture.face_select import choose_speaker, loudness_envelope, speaker_scores


def _speech(n, rate, fps, on):
    """Noise bursts in the frames where ``on`` is True (a loudness envelope with a known shape)."""
    rng = np.random.default_rng(0)
    per = rate // fps
    s = 0.001 * rng.standard_normal(n * per)
    for t in np.flatnonzero(on):
        s[t * per:(t + 1) * per] += 0.3 * rng.standard_normal(per)
    return s


def test_envelope_follows_the_loud_frames_and_is_nan_past_the_audio():
    on = np.zeros(50, bool)
    on[10:20] = on[30:35] = True
    env = loudness_envelope(_speech(50, 16000, 25, on), 16000, fps=25, n_frames=60)
    assert env.shape == (60,) and np.isnan(env[50:]).all()
    assert env[:50][on].min() > 40 and env[:50][~on].max() < 3
    stereo = loudness_envelope(np.stack([_speech(50, 16000, 25, on)] * 2, axis=1), 16000, fps=25, n_frames=50)
    np.testing.assert_allclose(stereo, env[:50], atol=1e-9)
    with pytest.raises(ValueError, match="positive"):
        loudness_envelope(np.zeros(10), 0, fps=25, n_frames=1)


def test_the_face_that_moves_with_the_sound_is_chosen_with_a_lead():
    rng = np.random.default_rng(1)
    n = 120
    on = np.zeros(n, bool)
    for a in (5, 30, 52, 80, 100):
        on[a:a + 9] = True
    env = loudness_envelope(_speech(n, 16000, 25, on), 16000, fps=25, n_frames=n)
    lead = 2   # the lips open two frames before the sound
    talker = np.roll(on.astype(float) * 0.3, -lead) + 0.02 * rng.random(n)
    other = np.zeros(n)
    for a in (12, 40, 66, 90):   # another sentence: open at other times
        other[a:a + 8] = 0.3
    other += 0.02 * rng.random(n)
    still = np.full(n, 0.05)
    talker[60:70] = np.nan       # the talker is not seen for a while
    choice = choose_speaker([other, still, talker], env)
    assert choice.index == 2
    assert choice.scores[2] > 0.8 and choice.scores[1] == 0.0 and choice.scores[0] < 0.3
    # without the lag the score drops: the lag search is what finds it
    assert speaker_scores([talker], env, max_lag=0)[0] < choice.scores[2] - 0.2


def test_faces_too_short_to_tell_score_nan_and_the_first_face_is_the_fallback():
    env = np.arange(50, dtype=float)
    unseen = np.full(50, np.nan)
    choice = choose_speaker([unseen, unseen], env)
    assert choice.index == 0 and np.isnan(choice.scores).all()
    with pytest.raises(ValueError, match="at least one face"):
        choose_speaker([], env)
