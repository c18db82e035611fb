"""Edit commands: do/undo round trips, merging and the affected frame ranges."""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path

import pytest

from vdub_studio.core.commands import (
    AddEventCommand,
    Aspect,
    Change,
    CommandStack,
    DeleteEventCommand,
    Document,
    FrameRange,
    MergeEventsCommand,
    MoveBoundaryCommand,
    SetCurveKeyCommand,
    SetEventKindCommand,
    SetEventStatusCommand,
    SetGainCommand,
    SetParamCommand,
    SplitEventCommand,
    curve_keys,
)
from vdub_studio.core.events import EventKind, EventStatus, LipEvent
from vdub_studio.core.project import MediaRef, Project
from vdub_studio.core.timebase import Timebase


@pytest.fixture
def doc() -> Document:
    ref = MediaRef("clip.mp4", 1, "0" * 64)
    proj = Project(Path("t.vdub"), ref, ref)
    proj.events = [LipEvent(1.0, 1.2, id="a"), LipEvent(2.0, 2.4, id="b", kind=EventKind.LABIODENTAL)]
    return Document(proj, Timebase(Fraction(25), 100))


def snapshot(doc: Document):
    p = doc.project
    return ([e.to_dict() for e in p.events], p.params, p.gain_map(), list(p.curve_overrides))


def test_move_boundary_changes_one_edge_and_reports_frames(doc):
    stack = CommandStack(doc)
    frames = stack.push(MoveBoundaryCommand("a", "end", 1.4)).frames
    e = doc.event("a")
    assert (e.start, e.end, e.status) == (1.0, 1.4, EventStatus.EDITED)
    # old [25, 30) and new [25, 35) frames, padded by the ramp's reach (one closure window, 3 frames)
    assert frames == FrameRange(25 - 3, 35 + 3)
    stack.undo()
    assert doc.event("a") == LipEvent(1.0, 1.2, id="a")


def test_every_move_of_a_boundary_is_its_own_step(doc):
    """A drag requests one move at its end: two drags of one boundary are two undo steps."""
    stack = CommandStack(doc)
    before = snapshot(doc)
    for t in (1.25, 1.3, 1.35):
        stack.push(MoveBoundaryCommand("a", "end", t))
    stack.push(MoveBoundaryCommand("a", "start", 0.9))
    assert len(stack.done) == 4
    stack.undo()
    assert doc.event("a").end == 1.35 and doc.event("a").start == 1.0
    stack.undo()
    assert doc.event("a").end == 1.3
    stack.undo()
    stack.undo()
    assert snapshot(doc) == before
    stack.redo()
    assert doc.event("a").end == 1.25


def test_move_rejects_bad_edge_and_inverted_interval(doc):
    with pytest.raises(ValueError, match="edge"):
        MoveBoundaryCommand("a", "middle", 1.0)
    with pytest.raises(ValueError, match="after its start"):
        MoveBoundaryCommand("a", "end", 0.5).do(doc)
    assert doc.event("a").end == 1.2


def test_add_and_delete_round_trip(doc):
    stack = CommandStack(doc)
    before = snapshot(doc)
    new = LipEvent(0.2, 0.3, id="c")
    assert stack.push(AddEventCommand(new)) == Change(FrameRange(5 - 3, 8 + 3), frozenset({Aspect.EVENTS}))
    assert [e.id for e in doc.events] == ["c", "a", "b"]
    with pytest.raises(ValueError, match="already exists"):
        AddEventCommand(new).do(doc)
    stack.push(DeleteEventCommand("a"))
    assert [e.id for e in doc.events] == ["c", "b"]
    stack.undo()
    stack.undo()
    assert snapshot(doc) == before


def test_split_and_merge(doc):
    stack = CommandStack(doc)
    before = snapshot(doc)
    stack.push(SplitEventCommand("b", 2.2, new_id="b2"))
    left, right = doc.event("b"), doc.event("b2")
    assert (left.start, left.end, right.start, right.end) == (2.0, 2.2, 2.2, 2.4)
    assert right.kind is EventKind.LABIODENTAL
    with pytest.raises(ValueError, match="not inside"):
        SplitEventCommand("a", 3.0).do(doc)
    stack.push(MergeEventsCommand("a", "b"))
    merged = doc.event("a")
    assert (merged.start, merged.end) == (1.0, 2.2)
    assert [e.id for e in doc.events] == ["a", "b2"]
    stack.undo()
    stack.undo()
    assert snapshot(doc) == before
    stack.redo()
    assert doc.event("b2").start == 2.2


def test_kind_and_status(doc):
    stack = CommandStack(doc)
    assert len(stack.push(SetEventKindCommand("a", EventKind.ROUNDING)).frames) > 0
    assert doc.event("a").kind is EventKind.ROUNDING
    # verifying changes no pixel
    assert len(stack.push(SetEventStatusCommand("a", EventStatus.VERIFIED)).frames) == 0
    assert doc.event("a").status is EventStatus.VERIFIED
    stack.undo()
    stack.undo()
    assert doc.event("a").kind is EventKind.BILABIAL and doc.event("a").status is EventStatus.AUTOMATIC


def test_gain_merges_within_one_gesture_and_undoes_to_absent(doc):
    stack = CommandStack(doc)
    for g in (1.1, 1.2, 1.5):
        assert stack.push(SetGainCommand("jawOpen", g, gesture=1)) == Change(FrameRange(0, 100), frozenset({Aspect.CURVES}))
    stack.push(SetGainCommand("mouthClose", 0.5, gesture=1))  # another curve: never merged
    assert len(stack.done) == 2
    assert doc.gains == {"jawOpen": 1.5, "mouthClose": 0.5}
    stack.push(SetGainCommand("mouthClose", 0.6))             # no gesture: its own step
    stack.push(SetGainCommand("mouthClose", 0.7))
    stack.push(SetGainCommand("mouthClose", 0.8, gesture=2))
    assert len(stack.done) == 5
    stack.undo()
    assert doc.gains["mouthClose"] == 0.7
    for _ in range(4):
        stack.undo()
    assert doc.gains == {}
    with pytest.raises(ValueError, match="gain"):
        SetGainCommand("jawOpen", -1.0)


def test_set_param(doc):
    stack = CommandStack(doc)
    stack.push(SetParamCommand("w_f", 500.0))
    stack.push(SetParamCommand("w_f", 400.0))      # two committed values: two steps
    assert doc.project.params.w_f == 400.0 and len(stack.done) == 2
    stack.push(SetParamCommand("w_f", 350.0, gesture="g"))
    stack.push(SetParamCommand("w_f", 300.0, gesture="g"))   # one gesture: one step
    stack.push(SetParamCommand("w_m", 5.0, gesture="g"))     # another field: its own step
    assert len(stack.done) == 4
    stack.undo()
    stack.undo()
    assert doc.project.params.w_f == 400.0 and doc.project.params.w_m == 10.0
    stack.undo()
    assert doc.project.params.w_f == 500.0
    stack.undo()
    assert doc.project.params.w_f == 1000.0
    with pytest.raises(ValueError, match="unknown method parameter"):
        SetParamCommand("nope", 1)


def test_curve_keys_set_move_delete(doc):
    stack = CommandStack(doc)
    stack.push(SetCurveKeyCommand("jawOpen", 10, 0.2))
    frames = stack.push(SetCurveKeyCommand("jawOpen", 50, 0.8)).frames
    # new key between key 10 and the end of the shot
    assert frames == FrameRange(10, 100)
    stack.push(SetCurveKeyCommand("jawOpen", 50, 0.7))  # a second drag of the key: its own step
    assert len(stack.done) == 3
    assert curve_keys(doc.project, "jawOpen") == [(10, 0.2), (50, 0.7)]
    # stored in the layout the synthesis stage reads
    from vdub_studio.synthesis.transfer import CurveOverride

    assert doc.project.curve_overrides[0] == CurveOverride("jawOpen", ((10, 0.2), (50, 0.7)))
    frames = stack.push(SetCurveKeyCommand("jawOpen", 10, None)).frames
    assert curve_keys(doc.project, "jawOpen") == [(50, 0.7)]
    assert frames == FrameRange(0, 51)
    stack.undo()
    stack.undo()
    assert curve_keys(doc.project, "jawOpen") == [(10, 0.2), (50, 0.8)]
    stack.undo()
    assert curve_keys(doc.project, "jawOpen") == [(10, 0.2)]
    stack.undo()
    assert doc.project.curve_overrides == ()
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        SetCurveKeyCommand("jawOpen", 3, 2.0)


def test_frame_range_is_clamped_to_shot(doc):
    assert doc.frames_of(3.9, 4.5) == FrameRange(97 - 3, 100)
    assert FrameRange(5, 2) == FrameRange(5, 5)
    assert 5 not in FrameRange(5, 5) and 5 in FrameRange(5, 6)
