"""Words for people: the labels, units and one-line tips the editor shows for every concept.

The code's names (``w_b``, ``english_dub``, ``closure_hit_rate_untouched``)
stay in the code and the docs; the window shows these. A metric carries its
aim, so the Metrics panel can colour it pass or attention.
"""

from __future__ import annotations

from dataclasses import dataclass

from vdub_studio.core.events import EventKind, EventSource, EventStatus

KIND_LABELS = {EventKind.BILABIAL: "closure (p b m)", EventKind.LABIODENTAL: "lip to teeth (f v)",
               EventKind.ROUNDING: "rounding (oo w)", EventKind.MIX: "keep original (mix)"}
SOURCE_LABELS = {EventSource.ALIGNMENT: "script", EventSource.RECOGNITION: "recognised speech",
                 EventSource.VISUAL: "dubber's lips", EventSource.MANUAL: "by hand",
                 EventSource.IMPORTED: "TextGrid"}
STATUS_LABELS = {EventStatus.AUTOMATIC: "automatic", EventStatus.EDITED: "edited", EventStatus.VERIFIED: "verified"}
#: The timeline's status legend (the same drawing rules as ``timeline.items.STATUS_PENS``).
STATUS_LEGEND_HTML = ("<span style='color:#c8c8c8'>&#9639; automatic: hatched, dashed outline</span> &nbsp; "
                      "<span style='color:#fad25a'>&#9632; edited: solid, yellow outline</span> &nbsp; "
                      "<span style='color:#5adc78'>&#10003; verified: solid, thick green outline</span> &nbsp; "
                      "<span style='color:#ffffff'>&#9633; selected: white frame</span>")
