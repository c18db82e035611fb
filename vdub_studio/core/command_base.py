"""The frame of every edit command: what a command edits, what it returns, and the undo stack.

A command stores identifiers and values, never references to live objects, so
it can be re-done after other edits. ``do`` and ``undo`` act on a
:class:`Document` (the project plus the target timebase) and return a
:class:`Change`: the :class:`FrameRange` of target frames whose output
changed, so the pipeline re-renders only those, and the :class:`Aspect` of the
document it changed, so each view refreshes only for what it shows. The
commands themselves are in :mod:`vdub_studio.core.event_commands` and
:mod:`vdub_studio.core.choice_commands`; :mod:`vdub_studio.core.commands`
gathers them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum
from typing import Any, ClassVar, Protocol

from vdub_studio.core.events import LipEvent
from vdub_studio.core.project import Project
from vdub_studio.core.timebase import Timebase

#: Frames of context added on each side of a changed event, in closure windows: the
#: enforcement's Gaussian ramp is zero beyond ``closure_window`` frames of an event
#: (:func:`vdub_studio.synthesis.enforce.enforce_events`), and so is the mix's ramp.
RAMP_WINDOWS = 1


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
        The open project; commands replace fields of its document (``project.events = ...``),
        each a new immutable snapshot.
    timebase : Timebase
        The target clock, used to turn seconds into frame ranges.
    """

    project: Project
    timebase: Timebase

    @property
    def events(self) -> tuple[LipEvent, ...]:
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
        self.project.events = sorted(events, key=lambda e: (e.start, e.end))

    def remove(self, event_id: str) -> LipEvent:
        """Remove and return the event with ``event_id``."""
        events = list(self.project.events)
        gone = events.pop(self.index_of(event_id))
        self.project.events = events
        return gone

    @property
    def gains(self) -> dict[str, float]:
        """Per-curve gains (a new dict: a command sets ``project.gains`` to change them)."""
        return self.project.gain_map()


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
    >>> from vdub_studio.core.commands import SetParamCommand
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


class CommandStack:
    """A minimal Qt-free undo stack (for the command line, scripts and tests).

    Examples
    --------
    >>> from fractions import Fraction
    >>> from pathlib import Path
    >>> from vdub_studio.core.commands import AddEventCommand, MoveBoundaryCommand
    >>> from vdub_studio.core.events import LipEvent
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
