"""Edit commands on the lip events: move a boundary, add, delete, split, merge, retype, re-status, replace.

Each is a :class:`~vdub_studio.core.command_base.Command` (``do``/``undo``
return a :class:`~vdub_studio.core.command_base.Change` with
``Aspect.EVENTS``). The events are ``project.events``, kept sorted by start;
deleting a detected event also records its span in ``project.suppressed``, so
that a new detection does not bring it back.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from vdub_studio.core.command_base import Aspect, Document, FrameRange, _Base
from vdub_studio.core.events import EventKind, EventSource, EventStatus, LipEvent, new_event_id

#: Event sources that the analysis produces (and would produce again).
DETECTED_SOURCES = (EventSource.ALIGNMENT, EventSource.RECOGNITION, EventSource.VISUAL)


def suppressed_spans(project) -> list[tuple[float, float]]:
    """The spans where the editor deleted a detected event; re-detection skips them.

    ``project`` is a :class:`~vdub_studio.core.project.Project` or its snapshot.

    Examples
    --------
    >>> from pathlib import Path
    >>> from vdub_studio.core.project import MediaRef, Project
    >>> ref = MediaRef("a.mp4", 0, "")
    >>> suppressed_spans(Project(Path("x.vdub"), ref, ref, suppressed=[[1.0, 1.2]]))
    [(1.0, 1.2)]
    """
    return list(project.suppressed)


@dataclass
class MoveBoundaryCommand(_Base):
    """Move the start or end of one event to a new time (seconds).

    A drag requests one move when it ends, so every move is its own undo
    step (two drags of one boundary are two steps; moves never merge). The
    moved event becomes *edited*.

    Parameters
    ----------
    event_id : str
    edge : {"start", "end"}
    new_time : float
    """

    aspects = frozenset({Aspect.EVENTS})

    event_id: str
    edge: str
    new_time: float
    _old: LipEvent | None = field(default=None, repr=False)
    id = 1

    def __post_init__(self) -> None:
        if self.edge not in ("start", "end"):
            raise ValueError(f"edge must be 'start' or 'end', got {self.edge!r}")

    @property
    def text(self) -> str:  # type: ignore[override]
        return f"Move event {self.edge}"

    def _do(self, doc: Document) -> FrameRange:
        old = doc.event(self.event_id)
        if self._old is None:
            self._old = old
        new = old.with_(**{self.edge: float(self.new_time)}, status=EventStatus.EDITED)
        doc.put(new)
        return doc.frames_of_event(old).union(doc.frames_of_event(new))

    def _undo(self, doc: Document) -> FrameRange:
        assert self._old is not None
        cur = doc.event(self.event_id)
        doc.put(self._old)
        return doc.frames_of_event(cur).union(doc.frames_of_event(self._old))


@dataclass
class AddEventCommand(_Base):
    """Add one event (its id must be new)."""

    aspects = frozenset({Aspect.EVENTS})

    event: LipEvent
    text = "Add event"

    def _do(self, doc: Document) -> FrameRange:
        try:
            doc.index_of(self.event.id)
        except KeyError:
            doc.put(self.event)
            return doc.frames_of_event(self.event)
        raise ValueError(f"an event with id {self.event.id!r} already exists")

    def _undo(self, doc: Document) -> FrameRange:
        doc.remove(self.event.id)
        return doc.frames_of_event(self.event)


@dataclass
class DeleteEventCommand(_Base):
    """Delete one event by id.

    Deleting an event that the analysis detected also records its span as
    suppressed, so that running the analysis again does not bring it back;
    undo lifts the suppression.
    """

    aspects = frozenset({Aspect.EVENTS})

    event_id: str
    _old: LipEvent | None = field(default=None, repr=False)
    text = "Delete event"

    def _do(self, doc: Document) -> FrameRange:
        self._old = doc.remove(self.event_id)
        if self._old.source in DETECTED_SOURCES:
            doc.project.suppressed = doc.project.suppressed + ((self._old.start, self._old.end),)
        return doc.frames_of_event(self._old)

    def _undo(self, doc: Document) -> FrameRange:
        assert self._old is not None
        doc.put(self._old)
        spans = list(doc.project.suppressed)
        span = (float(self._old.start), float(self._old.end))
        if span in spans:
            spans.remove(span)
            doc.project.suppressed = spans
        return doc.frames_of_event(self._old)


@dataclass
class ReplaceEventsCommand(_Base):
    """Replace the whole event list (the analysis's detections merged with the edits).

    ``events`` is the new list; the old one is kept for undo. The changed
    frames are those of every event that appears in only one of the two lists.
    """

    aspects = frozenset({Aspect.EVENTS})

    events: list
    text: str = "Detected events"
    _old: list | None = field(default=None, repr=False)

    def _changed(self, doc: Document, a: list, b: list) -> FrameRange:
        out = FrameRange(0, 0)
        for e in set(a).symmetric_difference(b):
            out = out.union(doc.frames_of_event(e))
        return out

    def _do(self, doc: Document) -> FrameRange:
        self._old = list(doc.project.events)
        new = sorted(self.events, key=lambda e: (e.start, e.end))
        doc.project.events = new
        return self._changed(doc, self._old, new)

    def _undo(self, doc: Document) -> FrameRange:
        assert self._old is not None
        now = list(doc.project.events)
        doc.project.events = self._old
        return self._changed(doc, now, self._old)


@dataclass
class SplitEventCommand(_Base):
    """Split one event at a time strictly inside it.

    The left part keeps the id; the right part gets ``new_id`` (chosen when
    the command is made, so redo recreates the same event).
    """

    aspects = frozenset({Aspect.EVENTS})

    event_id: str
    at: float
    new_id: str = field(default_factory=new_event_id)
    _old: LipEvent | None = field(default=None, repr=False)
    text = "Split event"

    def _do(self, doc: Document) -> FrameRange:
        old = doc.event(self.event_id)
        if not old.start < self.at < old.end:
            raise ValueError(f"split time {self.at:.3f} s is not inside the event [{old.start:.3f}, {old.end:.3f}]")
        self._old = old
        doc.put(old.with_(end=float(self.at), status=EventStatus.EDITED))
        doc.put(replace(old, start=float(self.at), status=EventStatus.EDITED, id=self.new_id))
        return doc.frames_of_event(old)

    def _undo(self, doc: Document) -> FrameRange:
        assert self._old is not None
        doc.remove(self.new_id)
        doc.put(self._old)
        return doc.frames_of_event(self._old)


@dataclass
class MergeEventsCommand(_Base):
    """Merge two events into one spanning both; the first id is kept."""

    aspects = frozenset({Aspect.EVENTS})

    first_id: str
    second_id: str
    _old: tuple[LipEvent, LipEvent] | None = field(default=None, repr=False)
    text = "Merge events"

    def _do(self, doc: Document) -> FrameRange:
        a, b = doc.event(self.first_id), doc.event(self.second_id)
        if a.id == b.id:
            raise ValueError("cannot merge an event with itself")
        self._old = (a, b)
        doc.remove(b.id)
        merged = a.with_(start=min(a.start, b.start), end=max(a.end, b.end), status=EventStatus.EDITED,
                         strength=max(a.strength, b.strength))
        doc.put(merged)
        return doc.frames_of_event(merged)

    def _undo(self, doc: Document) -> FrameRange:
        assert self._old is not None
        a, b = self._old
        doc.put(a)
        doc.put(b)
        return doc.frames_of(min(a.start, b.start), max(a.end, b.end))


@dataclass
class SetEventKindCommand(_Base):
    """Change what kind of event (bilabial, labiodental, rounding) an interval is."""

    aspects = frozenset({Aspect.EVENTS})

    event_id: str
    kind: EventKind
    _old: LipEvent | None = field(default=None, repr=False)
    text = "Set event kind"

    def _do(self, doc: Document) -> FrameRange:
        self._old = doc.event(self.event_id)
        doc.put(self._old.with_(kind=EventKind(self.kind), status=EventStatus.EDITED))
        return doc.frames_of_event(self._old)

    def _undo(self, doc: Document) -> FrameRange:
        assert self._old is not None
        doc.put(self._old)
        return doc.frames_of_event(self._old)


@dataclass
class SetEventStatusCommand(_Base):
    """Mark an event automatic, edited or verified (no frame changes)."""

    aspects = frozenset({Aspect.EVENTS})

    event_id: str
    status: EventStatus
    _old: LipEvent | None = field(default=None, repr=False)
    text = "Set event status"

    def _do(self, doc: Document) -> FrameRange:
        self._old = doc.event(self.event_id)
        doc.put(self._old.with_(status=EventStatus(self.status)))
        return FrameRange.empty()

    def _undo(self, doc: Document) -> FrameRange:
        assert self._old is not None
        doc.put(self._old)
        return FrameRange.empty()
