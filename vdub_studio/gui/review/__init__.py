"""Review area: target, dubber and composite viewers, previews and the transport."""

from vdub_studio.gui.review.preview import PreviewRequest, PreviewResult, PreviewService
from vdub_studio.gui.review.transport import PlaybackClock, Transport
from vdub_studio.gui.review.viewers import ReviewView

__all__ = ["PreviewRequest", "PreviewResult", "PreviewService", "PlaybackClock", "ReviewView", "Transport"]
