import numpy as np
import pytest

from vdub_studio.core.events import EventKind, EventSource, EventStatus, LipEvent
from vdub_studio.core.face_geometry import closed_threshold, track_lip_gap
from vdub_studio.speech import lip_events, lip_events_from_track, merge_event_sources
from vdub_studio.speech.align import Segment, SpeechAlignment
from vdub_studio.speech.events import DISAGREE_NOTE

from .conftest import make_track


def _al(phones, words=(), phone_word=(), source="alignment", unknown=()):
    return SpeechAlignment(
        words=tuple(Segment(*w) for w in words), phones=tuple(Segment(*p) for p in phones),
        source=source, reliable=source == "alignment", unknown_words=unknown, duration=2.0,
        phone_word=phone_word,
    )


HAND = [
    (0.10, 0.20, "M"), (0.20, 0.30, "AA"), (0.30, 0.40, "P"), (0.40, 0.50, "F"), (0.50, 0.60, "UW"),
    (0.60, 0.70, "V"), (0.70, 0.80, "IY"),
]


def test_events_from_hand_made_alignment():
    ev = lip_events(_al(HAND))
    kinds = [(e.kind, e.start, e.end) for e in ev]
    assert kinds == [
        (EventKind.BILABIAL, 0.10, 0.20),
        (EventKind.BILABIAL, 0.30, pytest.approx(0.37)),  # stop: closure only, before the burst
        (EventKind.LABIODENTAL, 0.40, 0.50),
        (EventKind.LABIODENTAL, 0.60, 0.70),
    ]
    for e in ev:
        assert e.status is EventStatus.AUTOMATIC and e.source is EventSource.ALIGNMENT
        assert 0 < e.confidence <= 1 and 0 < e.strength <= 1
    assert ev[0].strength == 1.0 and ev[2].strength < 1.0


def test_rounding_only_when_asked():
    assert not any(e.kind is EventKind.ROUNDING for e in lip_events(_al(HAND)))
    ev = lip_events(_al(HAND), kinds=[EventKind.ROUNDING])
    assert [(e.kind, e.start, e.end, e.label) for e in ev] == [(EventKind.ROUNDING, 0.5, 0.6, "UW")]


def test_recognition_events_are_marked_and_less_confident():
    a = lip_events(_al(HAND))[0]
    r = lip_events(_al(HAND, source="recognition"))[0]
    assert r.source is EventSource.RECOGNITION and r.confidence < a.confidence


def test_adjacent_closures_merge_and_short_ones_widen():
    ev = lip_events(_al([(0.5, 0.56, "M"), (0.56, 0.60, "B"), (0.6, 0.7, "AH"), (1.0, 1.01, "M")]),
                    min_duration=0.05)
    assert len(ev) == 2
    assert ev[0].start == 0.5 and ev[0].end == pytest.approx(0.56 + 0.7 * 0.04)
    assert ev[1].duration == pytest.approx(0.05) and ev[1].start == pytest.approx(0.98)


def test_labels_name_the_word_and_guessed_words_are_less_sure():
    al = _al([(0.1, 0.2, "B"), (0.2, 0.3, "AA"), (0.5, 0.6, "M")],
             words=[(0.1, 0.3, "ba"), (0.5, 0.6, "zorm")], phone_word=(0, 0, 1),
             unknown=(("zorm", "Z AO R M"),))
    ev = lip_events(al)
    assert ev[0].label == "B (ba)" and ev[1].label == "M (zorm)"
    assert ev[1].confidence < ev[0].confidence


def test_stop_closure_ends_at_the_burst():
    rate = 16000
    x = np.random.default_rng(0).normal(0, 0.2, 2 * rate).astype(np.float32)  # "vowel" noise
    x[int(0.30 * rate):int(0.37 * rate)] *= 0.001                           # closure silence
    # burst at 0.37 s, then speech continues
    ev = lip_events(_al([(0.2, 0.3, "AA"), (0.3, 0.42, "P"), (0.42, 0.6, "AA")]), samples=x, rate=rate)
    assert len(ev) == 1
    assert ev[0].start == pytest.approx(0.30)
    assert abs(ev[0].end - 0.37) <= 0.01


def test_lip_events_validates():
    with pytest.raises(TypeError):
        lip_events([Segment(0, 1, "M")])
    with pytest.raises(ValueError):
        lip_events(_al(HAND), samples=np.zeros(100, np.float32))
    with pytest.raises(ValueError):
        lip_events(_al(HAND), kinds=["smile"])


def _gaps(n=100, closures=((20, 23), (50, 52), (70, 71))):
    g = np.full(n, 1.5, np.float32) + 0.3 * np.sin(np.arange(n))  # open, moving mouth (5 cm wide)
    for a, b in closures:
        g[a:b] = 0.05
    return g


def test_lip_gap_and_adaptive_threshold():
    track = make_track(_gaps())
    gap = track_lip_gap(track)
    assert gap.shape == (100,)
    assert gap[21] == pytest.approx(0.05 / 5.0, rel=1e-4)
    assert gap[10] > 0.2
    thr = closed_threshold(gap)
    assert gap[21] < thr < np.nanmedian(gap)


def test_visual_closures_on_synthetic_track():
    ev = lip_events_from_track(make_track(_gaps(), fps=25.0))
    assert [(round(e.start, 3), round(e.end, 3)) for e in ev] == [(0.8, 0.92), (2.0, 2.08), (2.8, 2.84)]
    for e in ev:
        assert type(e.start) is float and type(e.end) is float
        assert e.kind is EventKind.BILABIAL and e.source is EventSource.VISUAL
        assert e.status is EventStatus.AUTOMATIC and 0 < e.confidence <= 1


def test_visual_ignores_rests_edges_and_invalid_frames():
    g = _gaps(closures=((0, 5), (30, 60), (80, 82)))
    valid = np.ones(100, bool)
    valid[79] = False  # the closure at 80 is not seen opening on its left
    ev = lip_events_from_track(make_track(g, valid=valid))
    assert ev == []


def test_visual_scale_invariance():
    a = lip_events_from_track(make_track(_gaps(), width=5.0))
    b = lip_events_from_track(make_track(_gaps() * 2, width=10.0))
    assert [(e.start, e.end) for e in a] == [(e.start, e.end) for e in b]


def test_visual_uses_audio_for_speech_and_timing():
    rate = 16000
    track = make_track(_gaps(), fps=25.0)
    x = np.random.default_rng(0).normal(0, 0.2, 4 * rate).astype(np.float32)
    x[int(1.5 * rate):] = 0.0                  # silence after 1.5 s: later closures are not speech
    x[int(0.81 * rate):int(0.91 * rate)] *= 0.001  # the acoustic closure inside the first run
    ev = lip_events_from_track(track, samples=x, rate=rate)
    assert len(ev) == 1
    assert abs(ev[0].start - 0.81) <= 0.01 and abs(ev[0].end - 0.91) <= 0.01


def test_visual_empty_track():
    assert lip_events_from_track(make_track(_gaps(), valid=np.zeros(100, bool))) == []


def _ev(s, e, src=EventSource.ALIGNMENT, kind=EventKind.BILABIAL, conf=0.8, label="B"):
    return LipEvent(s, e, kind, source=src, confidence=conf, label=label)


def test_merge_english_alignment_leads():
    audio = [_ev(0.1, 0.2), _ev(0.5, 0.6), _ev(0.7, 0.8, kind=EventKind.LABIODENTAL, label="F")]
    visual = [_ev(0.12, 0.22, EventSource.VISUAL, label="closed lips"),
              _ev(1.5, 1.6, EventSource.VISUAL, label="closed lips")]
    out = merge_event_sources(audio, visual, language_is_english=True)
    assert [(e.start, e.source) for e in out] == [(0.1, EventSource.ALIGNMENT), (0.5, EventSource.ALIGNMENT),
                                                   (0.7, EventSource.ALIGNMENT)]
    assert out[0].confidence > 0.8 and DISAGREE_NOTE not in out[0].label
    assert out[1].confidence < 0.8 and DISAGREE_NOTE in out[1].label
    assert out[2] == audio[2]
    assert out[0].id == audio[0].id


def test_merge_other_language_visual_leads():
    audio = [_ev(0.1, 0.2, EventSource.RECOGNITION), _ev(0.5, 0.6, EventSource.RECOGNITION),
             _ev(0.7, 0.8, EventSource.RECOGNITION, kind=EventKind.LABIODENTAL, label="F")]
    visual = [_ev(0.12, 0.22, EventSource.VISUAL, conf=0.6, label="closed lips"),
              _ev(1.5, 1.6, EventSource.VISUAL, conf=0.6, label="closed lips")]
    out = merge_event_sources(audio, visual, language_is_english=False)
    assert [(e.start, e.source) for e in out] == [(0.12, EventSource.VISUAL), (0.7, EventSource.RECOGNITION),
                                                   (1.5, EventSource.VISUAL)]
    assert out[0].confidence > 0.6 and out[2].confidence == 0.6


def test_other_language_drops_a_labiodental_inside_a_seen_closure():
    # the lips were seen closed at 1.5-1.6 s: an /f/ recognised there cannot be right
    audio = [_ev(1.52, 1.58, EventSource.RECOGNITION, kind=EventKind.LABIODENTAL, label="F"),
             _ev(2.0, 2.1, EventSource.RECOGNITION, kind=EventKind.LABIODENTAL, label="V")]
    visual = [_ev(1.5, 1.6, EventSource.VISUAL, conf=0.6, label="closed lips")]
    out = merge_event_sources(audio, visual, language_is_english=False)
    assert [(e.start, e.kind) for e in out] == [(1.5, EventKind.BILABIAL), (2.0, EventKind.LABIODENTAL)]
    # with an English script the alignment leads and keeps both
    out = merge_event_sources(audio, visual, language_is_english=True)
    assert sum(e.kind is EventKind.LABIODENTAL for e in out) == 2


def test_phrase_initial_closure_from_a_rest():
    rate = 16000
    g = _gaps(closures=((0, 12),))
    track = make_track(g, fps=25.0)
    assert lip_events_from_track(track) == []  # a rest alone is not an event
    x = np.zeros(4 * rate, np.float32)
    x[int(0.48 * rate):int(2.0 * rate)] = np.random.default_rng(0).normal(0, 0.2, int(1.52 * rate))
    ev = lip_events_from_track(track, samples=x, rate=rate)
    assert len(ev) == 1
    assert abs(ev[0].end - 0.48) <= 0.01 and ev[0].duration == pytest.approx(0.1, abs=0.011)
    assert "onset" in ev[0].label
    # Speech that starts long after the lips opened: no bilabial.
    late = np.zeros(4 * rate, np.float32)
    late[int(0.8 * rate):int(2.0 * rate)] = np.random.default_rng(0).normal(0, 0.2, int(1.2 * rate))
    assert lip_events_from_track(track, samples=late, rate=rate) == []


def test_a_lip_click_is_not_a_speech_onset():
    rate = 16000
    track = make_track(_gaps(closures=((0, 12),)), fps=25.0)
    x = np.zeros(4 * rate, np.float32)
    x[int(0.48 * rate):int(0.49 * rate)] = 0.5  # click as the lips part
    x[int(0.9 * rate):int(2.0 * rate)] = np.random.default_rng(0).normal(0, 0.2, int(1.1 * rate))
    assert lip_events_from_track(track, samples=x, rate=rate) == []


def test_puckered_near_closure_is_rounding_not_bilabial():
    g = _gaps()
    width = np.full(100, 5.0, np.float32)
    width[50:52] = 4.0  # the second run is narrow: a /w/
    ev = lip_events_from_track(make_track(g * width / 5.0, width=width))
    assert [round(e.start, 3) for e in ev] == [0.8, 2.8]
    ev_all = lip_events_from_track(make_track(g * width / 5.0, width=width), min_width_ratio=0.0)
    assert [round(e.start, 3) for e in ev_all] == [0.8, 2.0, 2.8]


def test_labiodentals_the_open_mouth_contradicts_are_dropped():
    from vdub_studio.speech.events import drop_open_mouth_labiodentals

    g = _gaps()
    g[40:44] = 0.2                      # the lower lip up at the teeth: a plausible /f/
    track = make_track(g, fps=25.0)
    tuck = _ev(40 / 25, 44 / 25, EventSource.RECOGNITION, kind=EventKind.LABIODENTAL, label="F")
    wide = _ev(60 / 25, 63 / 25, EventSource.RECOGNITION, kind=EventKind.LABIODENTAL, label="V")
    closure = _ev(60 / 25, 63 / 25, EventSource.RECOGNITION, label="P")
    kept = drop_open_mouth_labiodentals([tuck, wide, closure], track)
    assert kept == [tuck, closure]       # only the /v/ over a wide-open mouth goes
    assert drop_open_mouth_labiodentals([wide], track, factor=100.0) == [wide]

