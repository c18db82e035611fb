import numpy as np
import pytest

from vdub_studio.core.errors import SpeechError
from vdub_studio.core.progress import Progress
from vdub_studio.speech import align_speech
from vdub_studio.speech import g2p
from vdub_studio.speech.align import SpeechAlignment


def _noise(seconds=1.0, rate=16000):
    """Noise modulated at a syllable rate (4 Hz): speech-like in its level."""
    t = np.arange(int(seconds * rate)) / rate
    env = 0.5 * (1 - np.cos(2 * np.pi * 4 * t))
    return (np.random.default_rng(1).normal(0, 0.1, t.size) * env).astype(np.float32)


def test_steady_noise_is_not_speech():
    x = np.random.default_rng(1).normal(0, 0.1, 32000).astype(np.float32)
    with pytest.raises(SpeechError, match="no speech"):
        align_speech(x, 16000, script="hello")


def test_empty_track():
    with pytest.raises(SpeechError, match="empty"):
        align_speech(np.zeros(0, np.float32), 16000, script="hello")


def test_silent_track():
    with pytest.raises(SpeechError, match="silent"):
        align_speech(np.zeros(32000, np.float32), 16000, script="hello")
    with pytest.raises(SpeechError, match="silent"):
        align_speech(np.full(32000, 1e-5, np.float32), 16000)


def test_too_short_track():
    with pytest.raises(SpeechError, match="too short"):
        align_speech(_noise(0.05), 16000, script="hello")


@pytest.mark.parametrize("bad", [np.zeros((100, 2), np.float32), np.zeros(16000, np.int16)])
def test_bad_arrays(bad):
    with pytest.raises(SpeechError):
        align_speech(bad, 16000, script="hello")


def test_bad_rate():
    with pytest.raises(SpeechError, match="sample rate"):
        align_speech(_noise(), 0, script="hello")


def test_script_without_words():
    with pytest.raises(SpeechError, match="no words"):
        align_speech(_noise(), 16000, script=" ?! ")


def test_unknown_word_without_g2p_is_named(monkeypatch):
    monkeypatch.setattr(g2p, "espeak_available", lambda: False)
    with pytest.raises(SpeechError, match="zorblax"):
        align_speech(_noise(), 16000, script="hello zorblax")


def test_input_not_modified(espeak_speech):
    x, rate = espeak_speech("bob met a man")
    before = x.copy()
    align_speech(x, rate, script="bob met a man")
    assert np.array_equal(x, before)


def test_alignment_of_synthetic_speech(espeak_speech):
    x, rate = espeak_speech("bob met a man")
    assert rate != 16000  # exercises the resampling
    seen = []
    al = align_speech(x, rate, script="Bob met a man.", progress=Progress(lambda f, m: seen.append(f)))
    assert isinstance(al, SpeechAlignment)
    assert al.source == "alignment" and al.reliable
    assert [w.label for w in al.words] == ["bob", "met", "a", "man"]
    labels = [p.label for p in al.phones]
    assert labels[:3] == ["B", "AA", "B"] and labels.count("M") == 2
    for a, b in zip(al.phones, al.phones[1:]):
        assert a.start < a.end <= b.start + 1e-9
    assert 0.25 < al.phones[0].start < al.phones[-1].end < al.duration - 0.2
    assert seen and seen[-1] == pytest.approx(1.0)
    # Words contain their phones.
    for p, w in zip(al.phones, al.phone_word):
        assert al.words[w].start - 1e-9 <= p.start and p.end <= al.words[w].end + 1e-9


@pytest.mark.skipif(not g2p.espeak_available(), reason="espeak-ng is not installed")
def test_out_of_dictionary_name_gets_a_pronunciation(espeak_speech):
    x, rate = espeak_speech("my friend zorblax")
    al = align_speech(x, rate, script="My friend Zorblax")
    pron = al.pronunciations
    assert list(pron) == ["zorblax"]
    assert pron["zorblax"].split()[0] == "Z"
    assert [w.label for w in al.words] == ["my", "friend", "zorblax"]
    assert any(p.label == "B" for p in al.phones)


def test_recognition_without_script(espeak_speech):
    x, rate = espeak_speech("bob met a man")
    al = align_speech(x, rate)
    assert al.source == "recognition" and not al.reliable
    assert al.words == ()
    assert len(al.phones) >= 4
    assert {p.label for p in al.phones} <= g2p.ARPABET


def test_cancel():
    p = Progress()
    p.cancel()
    from vdub_studio.core.errors import Cancelled

    with pytest.raises(Cancelled):
        align_speech(_noise(), 16000, script="hello", progress=p)


def test_matching_script_fits(espeak_speech):
    from vdub_studio.speech.align import MIN_SCRIPT_FIT

    x, rate = espeak_speech("bob met a man")
    al = align_speech(x, rate, script="bob met a man")
    assert al.fit is not None and al.fit > MIN_SCRIPT_FIT and al.warnings == ()
    assert align_speech(x, rate).fit is None


def test_script_of_other_words_is_refused(espeak_speech):
    x, rate = espeak_speech("bob met a man")
    wrong = "seven green lizards quietly sang together"
    with pytest.raises(SpeechError, match="does not match|could not be aligned"):
        align_speech(x, rate, script=wrong)
    al = align_speech(x, rate, script=wrong, fallback=True)
    assert al.source == "recognition" and not al.reliable and al.words == () and al.phones
    (warning,) = al.warnings
    assert warning.startswith("the script was not used: it ") and "recognised in the audio" in warning
    assert "\n" not in warning


def test_empty_script_falls_back_with_a_warning(espeak_speech):
    x, rate = espeak_speech("bob met a man")
    al = align_speech(x, rate, script=" ?! ", fallback=True)
    assert al.source == "recognition"
    assert len(al.warnings) == 1 and "no words" in al.warnings[0]


def test_fallback_does_not_hide_bad_audio():
    with pytest.raises(SpeechError, match="silent"):
        align_speech(np.zeros(32000, np.float32), 16000, script="hello", fallback=True)
