"""Speech analysis on the real recordings with reference timings (``testdata/speech``)."""

from __future__ import annotations

import numpy as np
import pytest

from vdub_studio.bench.align import read_audio, read_grid_align, read_tier
from vdub_studio.core.events import EventKind, EventSource
from vdub_studio.speech import align_speech, lip_events, read_textgrid, write_textgrid

from tests.conftest import require

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def bobby(testdata):
    audio = require(testdata / "speech" / "praatio_bobby.wav")
    samples, rate = read_audio(audio)
    words = read_tier(testdata / "speech" / "praatio_bobby_words.TextGrid", ("word",))
    phones = read_tier(testdata / "speech" / "praatio_bobby_phones.TextGrid", ("phone",))
    al = align_speech(samples, rate, script=" ".join(w[2] for w in words))
    return samples, rate, phones, al


def test_bobby_bilabials_land_near_the_reference(bobby):
    _, rate, ref, al = bobby
    assert rate == 48000
    assert [w.label for w in al.words] == ["bobby", "ripped", "the", "ledger"]
    ref_b = [(s, e) for s, e, lab in ref if lab == "B"]
    got_b = [(p.start, p.end) for p in al.phones if p.label == "B"]
    assert len(got_b) == len(ref_b) == 2
    # The medial /b/ of "Bobby": both boundaries within 50 ms.
    assert abs(got_b[1][0] - ref_b[1][0]) <= 0.05 and abs(got_b[1][1] - ref_b[1][1]) <= 0.05
    # Its release, the end of the closure, within 50 ms of the reference too.
    assert abs(got_b[0][1] - ref_b[0][1]) <= 0.05
    p = next(p for p in al.phones if p.label == "P")
    ref_pt = next(s for s, e, lab in ref if lab == "PT")
    assert abs(p.start - ref_pt) <= 0.05


def test_bobby_events_and_textgrid(bobby, tmp_path):
    samples, rate, _, al = bobby
    ev = lip_events(al, samples=samples, rate=rate)
    bil = [e for e in ev if e.kind is EventKind.BILABIAL]
    assert len(bil) == 3 and all(e.source is EventSource.ALIGNMENT for e in bil)
    # The closure of the medial /b/ ends at its burst, near the reference end of B (0.279 s).
    assert abs(bil[1].end - 0.279) <= 0.03
    path = tmp_path / "bobby.TextGrid"
    write_textgrid(path, words=al.words, phones=al.phones, events=ev, duration=al.duration)
    words, phones, events = read_textgrid(path)
    assert words == list(al.words) and phones == list(al.phones)
    assert [(e.start, e.end, e.kind) for e in events] == [(e.start, e.end, e.kind) for e in ev]


def test_grid_word_timings(testdata):
    clip = require(testdata / "video" / "grid_id2_vcd_swwp2s.mpg")
    ref = read_grid_align(require(testdata / "video" / "grid_id2_vcd_swwp2s.align"))
    samples, rate = read_audio(clip)
    al = align_speech(samples, rate, script="set white with p 2 soon")
    assert [w.label for w in al.words] == ["set", "white", "with", "p", "two", "soon"]
    errors = [abs(w.start - r[0]) for w, r in zip(al.words, ref)] + [abs(w.end - r[1]) for w, r in zip(al.words, ref)]
    assert np.median(errors) <= 0.03
    p_word = al.words[3]
    assert abs(p_word.start - ref[3][0]) <= 0.05
    assert any(e.label.startswith("P (p)") for e in lip_events(al, samples=samples, rate=rate))


def test_mary_ipa_reference(testdata):
    audio = require(testdata / "speech" / "praatio_mary.wav")
    samples, rate = read_audio(audio)
    ref = read_tier(testdata / "speech" / "praatio_mary.TextGrid", ("phone",))
    al = align_speech(samples, rate, script="Mary rolled the barrel")
    m_ref = next((s, e) for s, e, lab in ref if lab == "m")
    b_ref = next((s, e) for s, e, lab in ref if lab == "b")
    m = next(p for p in al.phones if p.label == "M")
    b = next(p for p in al.phones if p.label == "B")
    for got, want in ((m, m_ref), (b, b_ref)):
        assert abs(got.start - want[0]) <= 0.05 and abs(got.end - want[1]) <= 0.05


def test_michael_flac_with_unknown_word(testdata):
    audio = require(testdata / "speech" / "mfa_michael.flac")
    samples, rate = read_audio(audio)
    al = align_speech(samples, rate, script=(testdata / "speech" / "mfa_michael.txt").read_text())
    assert "aligner" in al.pronunciations
    assert [w.label for w in al.words] == ["montreal", "forced", "aligner"]
    m = al.phones[0]
    assert m.label == "M" and abs(m.end - 0.11) <= 0.03


def test_unscripted_dub_is_recognised_and_flagged(testdata):
    clip = require(testdata / "video" / "sadtalker_WDA_KatieHill_000.mp4")
    samples, rate = read_audio(clip)
    al = align_speech(samples, rate)
    assert al.source == "recognition" and not al.reliable and al.words == ()
    assert len(al.phones) > 20
    ev = lip_events(al, samples=samples, rate=rate)
    assert ev and all(e.source is EventSource.RECOGNITION for e in ev)
    assert all(0 <= e.start < e.end <= al.duration + 0.05 for e in ev)


@pytest.mark.parametrize(
    "clip, script",
    [("grid_bbaf2n.mpg", "bin blue at f two now"), ("grid_pwij3p.mpg", "place white in j three please")],
)
def test_visual_closures_confirm_the_alignment(testdata, tracked, clip, script):
    from vdub_studio.speech import lip_events_from_track, merge_event_sources
    from vdub_studio.speech.events import DISAGREE_NOTE

    track = tracked(clip)
    samples, rate = read_audio(require(testdata / "video" / clip))
    al = align_speech(samples, rate, script=script)
    audio = [e for e in lip_events(al, samples=samples, rate=rate) if e.kind is EventKind.BILABIAL]
    visual = lip_events_from_track(track, samples=samples, rate=rate)
    assert len(audio) == 2 and visual
    assert all(e.source is EventSource.VISUAL for e in visual)
    merged = merge_event_sources(audio, visual, language_is_english=True)
    bil = [e for e in merged if e.kind is EventKind.BILABIAL]
    assert len(bil) == 2
    for before, after in zip(audio, bil):
        assert DISAGREE_NOTE not in after.label and after.confidence > before.confidence
    # Every aligned closure ends within 60 ms of the end of a closed-lip run.
    for e in audio:
        assert min(abs(v.end - e.end) for v in visual) <= 0.06
