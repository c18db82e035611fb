"""Qt-free edit commands: every change an editor makes to a project.

A command stores identifiers and values, never references to live objects, so
it can be re-done after other edits. ``do`` and ``undo`` act on a
:class:`Document` (the project plus the target timebase) and return a
:class:`Change`: the :class:`FrameRange` of target frames whose output
changed, so the pipeline re-renders only those, and the :class:`Aspect` of the
document it changed, so each view refreshes only for what it shows. The GUI
wraps commands in a ``QUndoStack`` adapter; the command line and tests use
:class:`CommandStack`.

Where edits live in the project
-------------------------------
- events: ``project.events`` (kept sorted by start time);
- parameters: ``project.params`` (a frozen :class:`~vdub_studio.core.project.MethodParams`);
- per-curve gains: ``project.extra["gains"]``, a ``{blendshape name: gain}`` dict;
- key-framed overrides: ``project.curve_overrides``, one dict per curve in the
  layout of ``synthesis.transfer.CurveOverride.to_dict``:
  ``{"name": str, "keys": [[frame, value], ...], "interpolation": "linear"}``;
- spans of deleted detected events: ``project.extra["suppressed_events"]``,
  ``[[start, end], ...]`` in seconds (re-detection skips them);
- the face followed in each clip: ``project.extra["target_face"]`` / ``["dubber_face"]``
  (an index from the left, an ``[x, y]`` pixel, or None: the capture's default);
- the teeth proxies' source frame: ``project.extra["teeth_frame"]`` (None: automatic).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from enum import Enum
from typing import Any, ClassVar, Protocol

from vdub_studio.core.consent import ConsentRecord
from vdub_studio.core.events import EventKind, EventSource, EventStatus, LipEvent, new_event_id
from vdub_studio.core.project import MethodParams, Project
from vdub_studio.core.timebase import Timebase

#: Frames of context added on each side of a changed event, in closure windows: the
#: enforcement's Gaussian ramp is zero beyond ``closure_window`` frames of an event
#: (:func:`vdub_studio.synthesis.enforce.enforce_events`), and so is the mix's ramp.
RAMP_WINDOWS = 1


#: Where the project keeps the spans of deleted detected events (``project.extra``).
SUPPRESSED_KEY = "suppressed_events"
#: Event sources that the analysis produces (and would produce again).
DETECTED_SOURCES = (EventSource.ALIGNMENT, EventSource.RECOGNITION, EventSource.VISUAL)


def suppressed_spans(project: Project) -> list[tuple[float, float]]:
    """The spans where the editor deleted a detected event; re-detection skips them.

    Examples
    --------
    >>> from vdub_studio.core.project import Project
    >>> p = Project.__new__(Project); p.extra = {SUPPRESSED_KEY: [[1.0, 1.2]]}
    >>> suppressed_spans(p)
    [(1.0, 1.2)]
    """
    return [(float(a), float(b)) for a, b in project.extra.get(SUPPRESSED_KEY, [])]


@dataclass(frozen=True)
class FrameRange:
    """Half-open range ``[start, stop)`` of target frames affected by an edit.

    Examples
    --------
    >>> FrameRange(2, 5).union(FrameRange(8, 9))
    FrameRange(start=2, stop=9)
    >>> len(FrameRange(3, 3))
    0
    """

    start: int
    stop: int

    def __post_init__(self) -> None:
        if self.stop < self.start:
            object.__setattr__(self, "stop", self.start)

    def __len__(self) -> int:
        return self.stop - self.start

    def __contains__(self, frame: object) -> bool:
        return isinstance(frame, int) and self.start <= frame < self.stop

    def union(self, other: "FrameRange") -> "FrameRange":
        """Smallest range covering both (an empty range is ignored)."""
        if not len(other):
            return self
        if not len(self):
            return other
        return FrameRange(min(self.start, other.start), max(self.stop, other.stop))

    @classmethod
    def empty(cls) -> "FrameRange":
        """No frame changed."""
        return cls(0, 0)


class Aspect(str, Enum):
    """What part of the document a command changed (a view refreshes only for what it shows)."""

    EVENTS = "events"      #: the lip events (and the spans of deleted detections)
    PARAMS = "params"      #: the method parameters
    CURVES = "curves"      #: per-curve gains and key-framed overrides
    FACES = "faces"        #: the face followed in a clip
    TEETH = "teeth"        #: the teeth proxies' source frame
    CONSENT = "consent"    #: the performers' consent records


@dataclass(frozen=True)
class Change:
    """What one edit changed: the target frames whose output may differ, and the aspects of the document.

    Examples
    --------
    >>> a = Change(FrameRange(2, 5), frozenset({Aspect.EVENTS}))
    >>> b = a.union(Change(FrameRange(8, 9), frozenset({Aspect.CURVES})))
    >>> b.frames, sorted(x.value for x in b.aspects)
    (FrameRange(start=2, stop=9), ['curves', 'events'])
    """

    frames: FrameRange
    aspects: frozenset[Aspect] = frozenset()

    def union(self, other: "Change") -> "Change":
        """Both changes as one (the union of their frames and of their aspects)."""
        return Change(self.frames.union(other.frames), self.aspects | other.aspects)


@dataclass
class Document:
    """What commands edit: the project and the target timebase it lives on.

    Parameters
    ----------
    project : Project
        The open project; commands change its events, params, gains and overrides.
    timebase : Timebase
        The target clock, used to turn seconds into frame ranges.
    """

    project: Project
    timebase: Timebase

    @property
    def events(self) -> list[LipEvent]:
        """The project's events (sorted by start)."""
        return self.project.events

    def all_frames(self) -> FrameRange:
        """Every frame of the shot."""
        return FrameRange(0, self.timebase.n_frames)

    def frames_of(self, start: float, end: float) -> FrameRange:
        """Frames touched by an event spanning ``[start, end)`` seconds, with its ramps."""
        fps = float(self.timebase.fps)
        pad = RAMP_WINDOWS * max(int(self.project.params.closure_window), 1)
        lo = max(int(math.floor(start * fps)) - pad, 0)
        hi = min(int(math.ceil(end * fps)) + pad, self.timebase.n_frames)
        return FrameRange(lo, hi)

    def frames_of_event(self, event: LipEvent) -> FrameRange:
        """Frames touched by ``event``."""
        return self.frames_of(event.start, event.end)

    def index_of(self, event_id: str) -> int:
        """Position of the event with ``event_id``.

        Raises
        ------
        KeyError
            If no such event exists.
        """
        for i, e in enumerate(self.project.events):
            if e.id == event_id:
                return i
        raise KeyError(f"no event with id {event_id!r}")

    def event(self, event_id: str) -> LipEvent:
        """The event with ``event_id``."""
        return self.project.events[self.index_of(event_id)]

    def put(self, event: LipEvent) -> None:
        """Replace the event of the same id, or insert it keeping the list sorted."""
        events = list(self.project.events)
        try:
            events[self.index_of(event.id)] = event
        except KeyError:
            events.append(event)
        # One slice assignment: a reader in another thread sees the old list or the new one,
        # never the empty list that an in-place sort shows while it runs.
        self.project.events[:] = sorted(events, key=lambda e: (e.start, e.end))

    def remove(self, event_id: str) -> LipEvent:
        """Remove and return the event with ``event_id``."""
        return self.project.events.pop(self.index_of(event_id))

    @property
    def suppressed(self) -> list[list[float]]:
        """Spans ``[start, end]`` where the editor deleted a detected event (see :func:`suppressed_spans`)."""
        return self.project.extra.setdefault(SUPPRESSED_KEY, [])

    @property
    def gains(self) -> dict[str, float]:
        """Per-curve gains (created on first use)."""
        return self.project.extra.setdefault("gains", {})


class Command(Protocol):
    """The protocol of an edit command.

    ``id`` is an integer shared by commands that may merge (``-1``: never);
    ``merge_with(other)`` absorbs a later command of the same id and returns
    True when it did.
    """

    id: int
    text: str

    def do(self, doc: Document) -> Change: ...

    def undo(self, doc: Document) -> Change: ...

    def merge_with(self, other: "Command") -> bool: ...


def same_gesture(a: Any, b: Any) -> bool:
    """Whether two commands come from one editing gesture (and so merge into one undo step).

    A widget gives the commands of one gesture (a spin-box arrow held down, a
    burst of wheel steps) the same ``gesture`` token; commands without a token
    never merge, so each committed value is its own undo step.

    Examples
    --------
    >>> same_gesture(SetParamCommand("w_f", 1.0, gesture=7), SetParamCommand("w_f", 2.0, gesture=7))
    True
    >>> same_gesture(SetParamCommand("w_f", 1.0), SetParamCommand("w_f", 2.0))
    False
    """
    ga, gb = getattr(a, "gesture", None), getattr(b, "gesture", None)
    return ga is not None and ga == gb


class _Base:
    """Defaults shared by the commands: each says which :class:`Aspect` it changes.

    A command implements ``_do`` and ``_undo`` (returning the frames);
    :meth:`do` and :meth:`undo` return them as a :class:`Change` with the
    command's ``aspects``.
    """

    id = -1
    text = "Edit"
    aspects: ClassVar[frozenset[Aspect]] = frozenset()

    def do(self, doc: Document) -> Change:
        """Apply the edit; what it changed."""
        return Change(self._do(doc), self.aspects)

    def undo(self, doc: Document) -> Change:
        """Revert the edit; what it changed."""
        return Change(self._undo(doc), self.aspects)

    def merge_with(self, other: Any) -> bool:
        return False


# ------------------------------------------------------------------ events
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
            doc.suppressed.append([self._old.start, self._old.end])
        return doc.frames_of_event(self._old)

    def _undo(self, doc: Document) -> FrameRange:
        assert self._old is not None
        doc.put(self._old)
        span = [self._old.start, self._old.end]
        if span in doc.suppressed:
            doc.suppressed.remove(span)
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
        doc.project.events[:] = new
        return self._changed(doc, self._old, new)

    def _undo(self, doc: Document) -> FrameRange:
        assert self._old is not None
        now = list(doc.project.events)
        doc.project.events[:] = self._old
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


# ------------------------------------------------------- curves and params
@dataclass
class SetGainCommand(_Base):
    """Set the gain of one blendshape curve.

    Changes of one curve merge only within one editing gesture (the same
    ``gesture`` token, see :func:`same_gesture`).
    """

    aspects = frozenset({Aspect.CURVES})

    curve: str
    gain: float
    _old: float | None = field(default=None, repr=False)
    _captured: bool = field(default=False, repr=False)
    gesture: Any = field(default=None, compare=False)
    id = 2
    text = "Set gain"

    def __post_init__(self) -> None:
        if not (math.isfinite(self.gain) and self.gain >= 0):
            raise ValueError(f"gain of {self.curve} must be a finite number >= 0, got {self.gain}")

    def _do(self, doc: Document) -> FrameRange:
        if not self._captured:
            self._old = doc.gains.get(self.curve)
            self._captured = True
        doc.gains[self.curve] = float(self.gain)
        return doc.all_frames()

    def _undo(self, doc: Document) -> FrameRange:
        if self._old is not None:
            doc.gains[self.curve] = self._old
        else:
            doc.gains.pop(self.curve, None)
        return doc.all_frames()

    def merge_with(self, other: Any) -> bool:
        if isinstance(other, SetGainCommand) and other.curve == self.curve and same_gesture(self, other):
            self.gain = other.gain
            return True
        return False


@dataclass
class SetParamCommand(_Base):
    """Set one field of :class:`MethodParams`.

    Changes of one field merge only within one editing gesture (the same
    ``gesture`` token, see :func:`same_gesture`).
    """

    aspects = frozenset({Aspect.PARAMS})

    name: str
    value: Any
    _old: Any = field(default=None, repr=False)
    gesture: Any = field(default=None, compare=False)
    id = 3

    def __post_init__(self) -> None:
        if self.name not in {f.name for f in fields(MethodParams)}:
            raise ValueError(f"unknown method parameter {self.name!r}")

    @property
    def text(self) -> str:  # type: ignore[override]
        return f"Set {self.name}"

    def _do(self, doc: Document) -> FrameRange:
        self._old = getattr(doc.project.params, self.name)
        doc.project.params = replace(doc.project.params, **{self.name: self.value})
        return doc.all_frames()

    def _undo(self, doc: Document) -> FrameRange:
        doc.project.params = replace(doc.project.params, **{self.name: self._old})
        return doc.all_frames()

    def merge_with(self, other: Any) -> bool:
        if isinstance(other, SetParamCommand) and other.name == self.name and same_gesture(self, other):
            self.value = other.value
            return True
        return False


def curve_keys(project: Project, curve: str) -> list[tuple[int, float]]:
    """The override keys ``(frame, value)`` of one curve, sorted by frame."""
    out: list[tuple[int, float]] = []
    for d in project.curve_overrides:
        if d.get("name") == curve:
            out.extend((int(f), float(v)) for f, v in d.get("keys", ()))
    return sorted(out)


@dataclass
class SetCurveKeyCommand(_Base):
    """Set (or with ``value=None`` delete) the override key of ``curve`` at ``frame``.

    A key drag requests one change when it ends, so every change is its own
    undo step (they never merge). The affected frames run from the previous key to the next one, where the
    override is interpolated.
    """

    aspects = frozenset({Aspect.CURVES})

    curve: str
    frame: int
    value: float | None
    _old: float | None = field(default=None, repr=False)
    _captured: bool = field(default=False, repr=False)
    id = 4
    text = "Set curve key"

    def __post_init__(self) -> None:
        if self.value is not None and not (math.isfinite(self.value) and 0.0 <= self.value <= 1.0):
            raise ValueError(f"curve key value must be in [0, 1], got {self.value}")
        if self.frame < 0:
            raise ValueError(f"curve key frame must be >= 0, got {self.frame}")

    def _span(self, doc: Document) -> FrameRange:
        frames = [f for f, _ in curve_keys(doc.project, self.curve)]
        before = [f for f in frames if f < self.frame]
        after = [f for f in frames if f > self.frame]
        lo = before[-1] if before else 0
        hi = after[0] + 1 if after else doc.timebase.n_frames
        return FrameRange(lo, hi)

    def _write(self, doc: Document, value: float | None) -> None:
        keys = dict(curve_keys(doc.project, self.curve))
        keys.pop(self.frame, None)
        if value is not None:
            keys[self.frame] = float(value)
        old = next((d for d in doc.project.curve_overrides if d.get("name") == self.curve), None)
        others = [d for d in doc.project.curve_overrides if d.get("name") != self.curve]
        if keys:
            others.append({"name": self.curve, "keys": [[f, v] for f, v in sorted(keys.items())],
                           "interpolation": (old or {}).get("interpolation", "linear")})
        others.sort(key=lambda d: str(d.get("name")))
        doc.project.curve_overrides[:] = others

    def _do(self, doc: Document) -> FrameRange:
        if not self._captured:
            self._old = dict(curve_keys(doc.project, self.curve)).get(self.frame)
            self._captured = True
        before = self._span(doc)
        self._write(doc, self.value)
        return before.union(self._span(doc))

    def _undo(self, doc: Document) -> FrameRange:
        before = self._span(doc)
        self._write(doc, self._old)
        return before.union(self._span(doc))


# ------------------------------------------------------------------ consent
@dataclass
class SetConsentCommand(_Base):
    """Replace the project's consent records (an add, an edit or a removal is one undo step).

    No frame changes: consent is carried by the exports' content credentials
    (``docs/provenance.md``), not drawn.
    """

    aspects = frozenset({Aspect.CONSENT})

    records: tuple[ConsentRecord, ...]
    _old: tuple[ConsentRecord, ...] | None = field(default=None, repr=False)
    text = "Edit consent records"

    def __post_init__(self) -> None:
        self.records = tuple(r.validated() for r in self.records)

    def _do(self, doc: Document) -> FrameRange:
        if self._old is None:
            self._old = tuple(doc.project.consent)
        doc.project.consent = list(self.records)
        return FrameRange.empty()

    def _undo(self, doc: Document) -> FrameRange:
        doc.project.consent = list(self._old or ())
        return FrameRange.empty()


# ------------------------------------------------------------ face and teeth
#: The clips whose face the editor chooses.
FACE_ROLES = ("target", "dubber")


@dataclass
class SetFaceChoiceCommand(_Base):
    """Choose the face to follow in the target or the dubber clip (None: the capture's default).

    No frame changes by itself: the face is captured again by the analysis the
    editor runs after a pick.
    """

    role: str
    choice: int | list | None
    _old: Any = field(default=None, repr=False)
    id = 41
    aspects = frozenset({Aspect.FACES})

    def __post_init__(self) -> None:
        if self.role not in FACE_ROLES:
            raise ValueError(f"role must be 'target' or 'dubber', got {self.role!r}")

    @property
    def text(self) -> str:  # type: ignore[override]
        return f"Choose the {self.role} face"

    def _do(self, doc: Document) -> FrameRange:
        key = f"{self.role}_face"
        self._old = doc.project.extra.get(key)
        doc.project.extra[key] = self.choice
        return FrameRange.empty()

    def _undo(self, doc: Document) -> FrameRange:
        doc.project.extra[f"{self.role}_face"] = self._old
        return FrameRange.empty()


@dataclass
class SetTeethFrameCommand(_Base):
    """Choose the target frame the teeth proxies are built from (None: automatic); every frame may change."""

    frame: int | None
    _old: Any = field(default=None, repr=False)
    id = 40
    text = "Set teeth frame"
    aspects = frozenset({Aspect.TEETH})

    def _do(self, doc: Document) -> FrameRange:
        if self.frame is not None and not 0 <= int(self.frame) < doc.timebase.n_frames:
            raise ValueError(f"teeth frame {self.frame} is outside the shot (0..{doc.timebase.n_frames - 1})")
        self._old = doc.project.extra.get("teeth_frame")
        doc.project.extra["teeth_frame"] = None if self.frame is None else int(self.frame)
        return doc.all_frames()

    def _undo(self, doc: Document) -> FrameRange:
        doc.project.extra["teeth_frame"] = self._old
        return doc.all_frames()


# ------------------------------------------------------------------- stack
class CommandStack:
    """A minimal Qt-free undo stack (for the command line, scripts and tests).

    Examples
    --------
    >>> from fractions import Fraction
    >>> from pathlib import Path
    >>> from vdub_studio.core.project import MediaRef
    >>> ref = MediaRef("a.mp4", 0, "")
    >>> doc = Document(Project(Path("x.vdub"), ref, ref), Timebase(Fraction(25), 100))
    >>> stack = CommandStack(doc)
    >>> _ = stack.push(AddEventCommand(LipEvent(1.0, 1.2, id="e1")))
    >>> _ = stack.push(MoveBoundaryCommand("e1", "end", 1.3))
    >>> _ = stack.push(MoveBoundaryCommand("e1", "end", 1.4))
    >>> len(stack.done), doc.event("e1").end  # each move is one undo step
    (3, 1.4)
    >>> _ = stack.undo(); doc.event("e1").end
    1.3
    """

    def __init__(self, doc: Document) -> None:
        self.doc = doc
        self.done: list[Any] = []
        self.undone: list[Any] = []

    def push(self, cmd: Any) -> Change:
        """Do ``cmd``, merging it into the previous command when allowed."""
        frames = cmd.do(self.doc)
        self.undone.clear()
        last = self.done[-1] if self.done else None
        if last is not None and cmd.id >= 0 and last.id == cmd.id and last.merge_with(cmd):
            return frames
        self.done.append(cmd)
        return frames

    def undo(self) -> Change:
        """Undo the last command (no-op when there is none)."""
        if not self.done:
            return Change(FrameRange.empty())
        cmd = self.done.pop()
        self.undone.append(cmd)
        return cmd.undo(self.doc)

    def redo(self) -> Change:
        """Redo the last undone command."""
        if not self.undone:
            return Change(FrameRange.empty())
        cmd = self.undone.pop()
        self.done.append(cmd)
        return cmd.do(self.doc)
