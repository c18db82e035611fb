"""A labelled interval of speech: the unit of words, phones and their refinement."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Segment"]


@dataclass(frozen=True)
class Segment:
    """A labelled interval in seconds.

    Examples
    --------
    >>> Segment(0.5, 0.6, "B").duration
    0.09999999999999998
    """

    start: float
    end: float
    label: str

    def __post_init__(self) -> None:
        if not self.end >= self.start:
            raise ValueError(f"segment {self.label!r} ends ({self.end}) before it starts ({self.start})")

    @property
    def duration(self) -> float:
        """Length in seconds."""
        return self.end - self.start
