import pytest

from vdub_studio.core.errors import SpeechError
from vdub_studio.core.events import EventKind, EventSource, EventStatus, LipEvent
from vdub_studio.speech import read_textgrid, write_textgrid
from vdub_studio.speech.align import Segment
from vdub_studio.speech.textgrid import decode_event_label

WORDS = [Segment(0.1, 0.4, "bobby"), Segment(0.45, 0.7, "ripped")]
PHONES = [Segment(0.1, 0.15, "B"), Segment(0.15, 0.3, "AA"), Segment(0.3, 0.35, "B"), Segment(0.35, 0.4, "IY"),
          Segment(0.45, 0.5, "R"), Segment(0.5, 0.6, "IH"), Segment(0.6, 0.7, "P")]
EVENTS = [
    LipEvent(0.1, 0.137, EventKind.BILABIAL, EventStatus.VERIFIED, 1.0, EventSource.ALIGNMENT, "B (bobby)", 0.9),
    LipEvent(0.123, 0.2, EventKind.ROUNDING, EventStatus.EDITED, 0.5, EventSource.MANUAL, "a|b", 0.45),
    LipEvent(0.6001, 0.6667, EventKind.LABIODENTAL, EventStatus.AUTOMATIC, 0.8, EventSource.VISUAL, "", 0.3),
]


def _strip(events):
    return [e.with_(id="x") for e in events]


def test_round_trip(tmp_path):
    path = tmp_path / "out.TextGrid"
    write_textgrid(path, words=WORDS, phones=PHONES, events=EVENTS, duration=1.2)
    words, phones, events = read_textgrid(path)
    assert words == WORDS and phones == PHONES
    assert _strip(events) == _strip(EVENTS)
    for a, b in zip(events, EVENTS):
        assert abs(a.start - b.start) < 1e-3 and abs(a.end - b.end) < 1e-3
    assert [p.name for p in tmp_path.iterdir()] == ["out.TextGrid"]  # no temporary left


def test_overlapping_events_use_extra_tiers(tmp_path):
    from praatio import textgrid

    path = tmp_path / "o.TextGrid"
    write_textgrid(path, events=EVENTS, duration=1.0)
    tg = textgrid.openTextgrid(str(path), includeEmptyIntervals=False)
    assert tg.tierNames == ("words", "phones", "events", "events 2")


def test_hand_made_labels():
    e = decode_event_label("bilabial|verified", 1.0, 1.1)
    assert e.kind is EventKind.BILABIAL and e.status is EventStatus.VERIFIED and e.source is EventSource.IMPORTED
    e = decode_event_label("F", 1.0, 1.1)
    assert e.kind is EventKind.LABIODENTAL and e.status is EventStatus.EDITED
    with pytest.raises(SpeechError, match="smile"):
        decode_event_label("smile", 1.0, 1.1)
    with pytest.raises(SpeechError):
        decode_event_label("bilabial|strength=lots", 1.0, 1.1)


def test_read_reference_style_textgrid(tmp_path):
    path = tmp_path / "ref.TextGrid"
    path.write_text(
        'File type = "ooTextFile"\nObject class = "TextGrid"\n\nxmin = 0\nxmax = 1\ntiers? <exists>\nsize = 2\n'
        'item []:\n    item [1]:\n        class = "IntervalTier"\n        name = "phone"\n        xmin = 0\n'
        '        xmax = 1\n        intervals: size = 2\n        intervals [1]:\n            xmin = 0\n'
        '            xmax = 0.5\n            text = "M"\n        intervals [2]:\n            xmin = 0.5\n'
        '            xmax = 1\n            text = ""\n    item [2]:\n        class = "IntervalTier"\n'
        '        name = "events"\n        xmin = 0\n        xmax = 1\n        intervals: size = 1\n'
        '        intervals [1]:\n            xmin = 0.1\n            xmax = 0.4\n            text = "bilabial"\n'
    )
    words, phones, events = read_textgrid(path)
    assert words == [] and phones == [Segment(0.0, 0.5, "M")]
    assert [(e.start, e.end, e.kind) for e in events] == [(0.1, 0.4, EventKind.BILABIAL)]


def test_errors(tmp_path):
    with pytest.raises(SpeechError, match="not found"):
        read_textgrid(tmp_path / "missing.TextGrid")
    bad = tmp_path / "bad.TextGrid"
    bad.write_text("hello")
    with pytest.raises(SpeechError, match="bad.TextGrid"):
        read_textgrid(bad)
    with pytest.raises(ValueError, match="overlaps"):
        write_textgrid(tmp_path / "x.TextGrid", phones=[Segment(0, 0.5, "A"), Segment(0.4, 0.6, "B")], duration=1)
    with pytest.raises(ValueError, match="outside"):
        write_textgrid(tmp_path / "x.TextGrid", words=[Segment(0, 2.0, "a")], duration=1)
    assert not (tmp_path / "x.TextGrid").exists()


def test_failed_write_leaves_target_untouched(tmp_path):
    path = tmp_path / "keep.TextGrid"
    path.write_text("original")
    with pytest.raises(ValueError):
        write_textgrid(path, words=[Segment(0, 2.0, "a")], duration=1)
    assert path.read_text() == "original"
