"""Deleting a detected event keeps it deleted through a re-analysis; detections apply as one command."""

from __future__ import annotations

from fractions import Fraction

import pytest

from vdub_studio.core.commands import (
    Aspect,
    DeleteEventCommand,
    Document,
    ReplaceEventsCommand,
    suppressed_spans,
)
from vdub_studio.core.events import EventKind, EventSource, EventStatus, LipEvent
from vdub_studio.core.project import MediaRef, Project
from vdub_studio.core.timebase import Timebase
from vdub_studio.pipeline.motion import merge_with_edits


@pytest.fixture
def doc(tmp_path):
    ref = MediaRef("clip.mp4", 1, "0" * 64)
    proj = Project(tmp_path / "p.vdub", ref, ref)
    proj.events = [LipEvent(0.6, 0.8, id="auto", source=EventSource.ALIGNMENT),
                   LipEvent(1.6, 1.8, id="mine", source=EventSource.MANUAL, status=EventStatus.EDITED)]
    return Document(proj, Timebase(Fraction(25), 75))


def test_deleting_a_detected_event_suppresses_its_span_until_undone(doc):
    cmd = DeleteEventCommand("auto")
    cmd.do(doc)
    assert suppressed_spans(doc.project) == [(0.6, 0.8)]
    # the same closure detected again (new id) is not brought back
    redetected = [LipEvent(0.6, 0.8, source=EventSource.ALIGNMENT), LipEvent(2.2, 2.3, source=EventSource.ALIGNMENT)]
    merged = merge_with_edits(doc.project.events, redetected, suppressed_spans(doc.project))
    assert [(e.start, e.end) for e in merged] == [(1.6, 1.8), (2.2, 2.3)]
    cmd.undo(doc)
    assert suppressed_spans(doc.project) == [] and doc.event("auto").start == 0.6
    merged = merge_with_edits(doc.project.events, redetected, suppressed_spans(doc.project))
    assert [(e.start, e.end) for e in merged] == [(0.6, 0.8), (1.6, 1.8), (2.2, 2.3)]


def test_deleting_a_manual_event_suppresses_nothing(doc):
    DeleteEventCommand("mine").do(doc)
    assert doc.project.suppressed == ()


def test_suppression_is_saved_with_the_project(doc, tmp_path):
    (tmp_path / "t.mp4").write_bytes(b"t")
    proj = Project.create(tmp_path / "s.vdub", tmp_path / "t.mp4", tmp_path / "t.mp4")
    proj.events = [LipEvent(0.6, 0.8, id="auto", source=EventSource.VISUAL)]
    d = Document(proj, doc.timebase)
    DeleteEventCommand("auto").do(d)
    proj.save()
    assert suppressed_spans(Project.load(proj.folder)) == [(0.6, 0.8)]


def test_unchanged_detection_keeps_its_event_and_id(doc):
    again = [LipEvent(0.6, 0.8, id="new", source=EventSource.ALIGNMENT)]
    merged = merge_with_edits(doc.project.events, again)
    assert [e.id for e in merged] == ["auto", "mine"]
    moved = [LipEvent(0.64, 0.8, id="new", source=EventSource.ALIGNMENT)]
    assert [e.id for e in merge_with_edits(doc.project.events, moved)] == ["new", "mine"]


def test_replace_events_is_one_undoable_step_with_the_frames_that_changed(doc):
    before = list(doc.project.events)
    new = [before[1], LipEvent(2.2, 2.3, kind=EventKind.BILABIAL, id="n")]
    cmd = ReplaceEventsCommand(new)
    changed = cmd.do(doc).frames
    assert [e.id for e in doc.project.events] == ["mine", "n"]
    # the frames of the dropped event (0.6-0.8 s) and of the added one (2.2-2.3 s), with ramps
    assert changed.start <= 15 and changed.stop >= 58
    back = cmd.undo(doc)
    assert list(doc.project.events) == before and back.frames == changed and back.aspects == {Aspect.EVENTS}
    assert ReplaceEventsCommand(list(before)).do(doc).frames == doc.frames_of(0, 0).empty()
