"""The Praat-like timeline: audio, word, phone and lip-event tiers on one time axis."""

from vdub_studio.gui.timeline.model import TimeSelectionModel
from vdub_studio.gui.timeline.view import TimelineView, connect_timeline_edits

__all__ = ["TimeSelectionModel", "TimelineView", "connect_timeline_edits"]
