"""Lip events: the intervals on the target timeline where the mouth must do something.

An event is a closed interval of *target frames* ``[start, end)`` with a kind
(bilabial closure, labiodental, rounding, or a *mix* interval in which the
original mouth is partly kept), a status (automatic, edited,
verified), a strength in [0, 1] and the source it came from. Events are plain
values; edits replace them through command objects (``core.commands``).
"""

from __future__ import annotations

import enum
import math
import uuid
from dataclasses import asdict, dataclass, field, replace


class EventKind(str, enum.Enum):
    """What the mouth must do inside the interval."""

    BILABIAL = "bilabial"          #: /p b m/: lips closed
    LABIODENTAL = "labiodental"    #: /f v/: lower lip to upper teeth
    ROUNDING = "rounding"          #: rounded vowels: pucker
    MIX = "mix"                    #: keep part of the original mouth: the synthesised one weighs ``strength``


class EventStatus(str, enum.Enum):
    """How far a person has checked the event."""

    AUTOMATIC = "automatic"
    EDITED = "edited"
    VERIFIED = "verified"


class EventSource(str, enum.Enum):
    """Where an event was found."""

    ALIGNMENT = "alignment"        #: forced alignment of the script
    RECOGNITION = "recognition"    #: phone recognition without a script (less reliable)
    VISUAL = "visual"              #: the dubber's tracked lips, refined with the audio
    MANUAL = "manual"              #: drawn by the editor
    IMPORTED = "imported"          #: read from a TextGrid


def new_event_id() -> str:
    """A fresh, stable identifier for an event."""
    return uuid.uuid4().hex[:12]


@dataclass(frozen=True)
class LipEvent:
    """One lip event on the target timeline.

    Parameters
    ----------
    start, end : float
        Interval in seconds on the target timeline, ``start < end``.
    kind : EventKind
    status : EventStatus
    strength : float
        How strongly the event is enforced, in [0, 1].
    source : EventSource
    label : str
        The phone or word it came from (for display), may be empty.
    confidence : float
        The detector's confidence in [0, 1].
    id : str
        Stable identifier used by edit commands.

    Examples
    --------
    >>> e = LipEvent(1.0, 1.1, EventKind.BILABIAL)
    >>> round(e.duration, 3)
    0.1
    >>> LipEvent.from_dict(e.to_dict()) == e
    True
    """

    start: float
    end: float
    kind: EventKind = EventKind.BILABIAL
    status: EventStatus = EventStatus.AUTOMATIC
    strength: float = 1.0
    source: EventSource = EventSource.ALIGNMENT
    label: str = ""
    confidence: float = 1.0
    id: str = field(default_factory=new_event_id)

    def __post_init__(self) -> None:
        if not (isinstance(self.start, (int, float)) and isinstance(self.end, (int, float))
                and math.isfinite(self.start) and math.isfinite(self.end)):
            raise ValueError(f"event times must be finite numbers, got {self.start!r}..{self.end!r}")
        if not self.end > self.start:
            raise ValueError(f"event end {self.end} must be after its start {self.start}")
        if not 0.0 <= self.strength <= 1.0:
            raise ValueError(f"event strength must be in [0, 1], got {self.strength}")
        object.__setattr__(self, "kind", EventKind(self.kind))
        object.__setattr__(self, "status", EventStatus(self.status))
        object.__setattr__(self, "source", EventSource(self.source))

    @property
    def duration(self) -> float:
        """Length in seconds."""
        return self.end - self.start

    def with_(self, **changes) -> "LipEvent":
        """A copy with some fields changed (the id is kept)."""
        return replace(self, **changes)

    def to_dict(self) -> dict:
        """A JSON-ready dictionary."""
        d = asdict(self)
        for k in ("kind", "status", "source"):
            d[k] = d[k].value
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "LipEvent":
        """Inverse of :meth:`to_dict`."""
        return cls(**d)
