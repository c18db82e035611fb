"""The target timeline: the master clock of a project.

Frame ``t`` of a timeline with rate ``fps`` covers ``[t / fps, (t + 1) / fps)``.
Every other clock (the dubber clip, the dubbed audio) is mapped onto it.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

import numpy as np


@dataclass(frozen=True)
class Timebase:
    """A constant-rate frame clock.

    Parameters
    ----------
    fps : Fraction
        Frames per second, exact (for example ``Fraction(30000, 1001)``).
    n_frames : int
        Number of frames on the timeline.

    Examples
    --------
    >>> tb = Timebase(Fraction(25), 75)
    >>> tb.duration
    3.0
    >>> tb.frame_at(1.0)
    25
    """

    fps: Fraction
    n_frames: int

    def __post_init__(self) -> None:
        if self.fps <= 0:
            raise ValueError(f"fps must be positive, got {self.fps}")
        if self.n_frames < 0:
            raise ValueError(f"n_frames must be >= 0, got {self.n_frames}")

    @property
    def duration(self) -> float:
        """Length in seconds."""
        return float(self.n_frames / self.fps)

    def time_of(self, frame: int | np.ndarray) -> float | np.ndarray:
        """Start time in seconds of ``frame``."""
        return np.asarray(frame, dtype=np.float64) / float(self.fps) if isinstance(frame, np.ndarray) else float(frame / self.fps)

    def frame_at(self, seconds: float) -> int:
        """The frame whose interval contains ``seconds`` (clamped to the timeline)."""
        t = int(np.floor(seconds * float(self.fps) + 1e-9))
        return int(min(max(t, 0), max(self.n_frames - 1, 0)))

    def nearest_frame_boundary(self, seconds: float) -> int:
        """The frame boundary (0..n_frames) nearest to ``seconds``; used to snap edits."""
        t = int(round(seconds * float(self.fps)))
        return int(min(max(t, 0), self.n_frames))

    def times(self) -> np.ndarray:
        """Start time of every frame, shape ``(n_frames,)``."""
        return np.arange(self.n_frames, dtype=np.float64) / float(self.fps)
