"""Speech analysis of the dubbed audio: alignment, lip events and TextGrid exchange."""

from vdub_studio.speech.align import Segment, SpeechAlignment, align_speech
from vdub_studio.speech.text import normalize_script

__all__ = ["Segment", "SpeechAlignment", "align_speech", "normalize_script"]
