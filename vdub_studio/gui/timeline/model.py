"""One time model that every plot, viewer and the transport follow.

It owns the visible window, the playhead, the selected time span and the
selected event, so zooming the timeline, stepping frames and picking an event
stay in step everywhere (MFA Anchor-annotator's selection model).
"""

from __future__ import annotations

from PySide6.QtCore import QObject, Signal

from vdub_studio.core.timebase import Timebase


class TimeSelectionModel(QObject):
    """Visible window, playhead and selection on the target timeline (seconds)."""

    window_changed = Signal(float, float)
    playhead_moved = Signal(float)
    selection_changed = Signal(float, float)   #: (start, end); equal values mean "none"
    event_selected = Signal(str)               #: "" when none
    marks_changed = Signal(float, float)       #: (in, out) in seconds; -1 where a mark is not set

    MIN_SPAN = 0.05

    def __init__(self, timebase: Timebase, parent: QObject | None = None) -> None:
        super().__init__(parent)
        self.timebase = timebase
        self.duration = max(timebase.duration, 1e-3)
        self.window = (0.0, self.duration)
        self.playhead = 0.0
        self.selection = (0.0, 0.0)
        self.selected_event = ""
        #: In and out marks (I / O): the in mark is a frame's start, the out mark the end of the
        #: frame it was set on (NLE marks include their frame); None when not set.
        self.mark_in: float | None = None
        self.mark_out: float | None = None
        #: The timecode label of frame 0, as a frame count (the clip's start timecode; 0: 00:00:00:00).
        self.tc_start = 0

    # -------------------------------------------------------------- frames
    @property
    def fps(self) -> float:
        return float(self.timebase.fps)

    @property
    def frame(self) -> int:
        """The frame under the playhead."""
        return self.timebase.frame_at(self.playhead + 1e-6)

    @property
    def last_frame_start(self) -> float:
        """Where the playhead stands on the last frame (the shot's end is one frame later)."""
        return self.timebase.time_of(max(self.timebase.n_frames - 1, 0))

    def snap(self, seconds: float) -> float:
        """``seconds`` moved to the nearest frame boundary."""
        return self.timebase.nearest_frame_boundary(seconds) / self.fps

    # ------------------------------------------------------------- setters
    def set_window(self, start: float, end: float) -> None:
        """Show ``[start, end]``, clamped to the shot and to a minimum span."""
        span = min(max(end - start, self.MIN_SPAN), self.duration)
        start = min(max(start, 0.0), self.duration - span)
        new = (start, start + span)
        if max(abs(new[0] - self.window[0]), abs(new[1] - self.window[1])) > 1e-9:
            self.window = new
            self.window_changed.emit(*new)

    def zoom(self, factor: float, centre: float | None = None) -> None:
        """Zoom the window by ``factor`` (< 1 zooms in) around ``centre``."""
        a, b = self.window
        c = self.playhead if centre is None else centre
        self.set_window(c - (c - a) * factor, c + (b - c) * factor)

    def scroll(self, fraction: float) -> None:
        """Scroll by ``fraction`` of the visible span."""
        a, b = self.window
        d = (b - a) * fraction
        self.set_window(a + d, b + d)

    def set_playhead(self, seconds: float) -> None:
        """Move the playhead (at most to the last frame's start); the window follows when it leaves the view."""
        seconds = min(max(seconds, 0.0), self.last_frame_start)
        if abs(seconds - self.playhead) < 1e-9:
            return
        self.playhead = seconds
        self.playhead_moved.emit(seconds)
        a, b = self.window
        if not a <= seconds <= b:
            self.set_window(seconds - (b - a) * 0.1, seconds + (b - a) * 0.9)

    def set_frame(self, frame: int) -> None:
        """Put the playhead at the start of ``frame`` (clamped)."""
        frame = min(max(int(frame), 0), max(self.timebase.n_frames - 1, 0))
        self.set_playhead(self.timebase.time_of(frame))

    def step(self, frames: int) -> None:
        """Move the playhead by whole frames."""
        self.set_frame(self.frame + frames)

    def set_in(self) -> None:
        """Mark in at the playhead's frame (I)."""
        self.mark_in = self.timebase.time_of(self.frame)
        if self.mark_out is not None and self.mark_out <= self.mark_in:
            self.mark_out = None
        self._marks_changed()

    def set_out(self) -> None:
        """Mark out at the end of the playhead's frame (O)."""
        self.mark_out = self.timebase.time_of(self.frame + 1)
        if self.mark_in is not None and self.mark_in >= self.mark_out:
            self.mark_in = None
        self._marks_changed()

    def clear_marks(self) -> None:
        """Forget both marks (Alt+X)."""
        self.mark_in = self.mark_out = None
        self._marks_changed()

    def marked_range(self) -> tuple[float, float] | None:
        """``(in, out)`` with the shot's ends standing in for a missing mark; None when neither is set."""
        if self.mark_in is None and self.mark_out is None:
            return None
        return (self.mark_in or 0.0, self.duration if self.mark_out is None else self.mark_out)

    def _marks_changed(self) -> None:
        self.marks_changed.emit(-1.0 if self.mark_in is None else self.mark_in,
                                -1.0 if self.mark_out is None else self.mark_out)

    def set_selection(self, start: float, end: float) -> None:
        """Select the span ``[start, end]`` (in any order)."""
        a, b = sorted((max(start, 0.0), min(end, self.duration)))
        if (a, b) != self.selection:
            self.selection = (a, b)
            self.selection_changed.emit(a, b)

    def select_event(self, event_id: str, start: float = 0.0, end: float = 0.0) -> None:
        """Select an event (and its span); ``""`` clears."""
        if end > start:
            self.set_selection(start, end)
        if event_id != self.selected_event:
            self.selected_event = event_id
            self.event_selected.emit(event_id)
