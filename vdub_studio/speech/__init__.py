"""Speech analysis of the dubbed audio: alignment, lip events and TextGrid exchange.

- :func:`align_speech`: forced alignment of a script (or phone recognition without one)
  with pocketsphinx, giving a :class:`SpeechAlignment` of words and phones.
- :func:`lip_events`: bilabial, labiodental (and rounding) events from the phones.
- :func:`lip_events_from_track`: bilabial closures seen on the dubber's tracked lips
  (language independent), refined with the audio.
- :func:`merge_event_sources`: alignment leads for English, the lips lead otherwise.
- :func:`write_textgrid` / :func:`read_textgrid`: Praat TextGrid exchange.
"""

from vdub_studio.speech.align import Segment, SpeechAlignment, align_speech
from vdub_studio.speech.events import lip_events, lip_events_from_track, merge_event_sources
from vdub_studio.speech.text import normalize_script
from vdub_studio.speech.textgrid import read_textgrid, write_textgrid

__all__ = [
    "Segment", "SpeechAlignment", "align_speech", "lip_events", "lip_events_from_track",
    "merge_event_sources", "normalize_script", "read_textgrid", "write_textgrid",
]
