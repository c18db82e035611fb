"""Source timecode of a clip or an audio file: where its first frame (or sample) sits in the day.

A picture file carries its start as a SMPTE timecode (MOV ``tmcd`` track, MP4 or
MXF timecode tag), read through FFmpeg's ``timecode`` metadata and converted with
OpenTimelineIO's :func:`opentimelineio.opentime.from_timecode` (drop-frame
included). A Broadcast WAV stem carries it as ``time_reference`` in its ``bext``
chunk: the number of samples since midnight. Both are returned as seconds of
real time since midnight, so a stem and a shot are placed against each other by
subtracting them (docs/architecture.md, "Timing").
"""

from __future__ import annotations

import os
from fractions import Fraction

from vdub_studio.media._container import open_input


def _video_timecode(container) -> tuple[str, Fraction] | None:
    vs = container.streams.video[0] if container.streams.video else None
    texts = [s.metadata.get("timecode") for s in container.streams] + [container.metadata.get("timecode")]
    text = next((t for t in texts if t), None)
    if text is None or vs is None:
        return None
    rate = vs.average_rate or vs.guessed_rate or vs.base_rate
    return (text, Fraction(rate)) if rate else None


def timecode_seconds(text: str, fps: Fraction | float) -> float:
    """Seconds since midnight of the frame a SMPTE timecode names (``;`` before the frames: drop-frame).

    Examples
    --------
    >>> timecode_seconds("01:00:10:05", 25)
    3610.2
    """
    from opentimelineio import opentime

    fps = Fraction(fps).limit_denominator(100000)   # 29.97002997... -> 30000/1001
    t = opentime.from_timecode(text.strip(), float(fps))
    return float(int(round(t.value)) / fps)


def start_of_day(path: str | os.PathLike) -> float | None:
    """Seconds since midnight of the first frame of a video, or first sample of an audio file; None if it carries no timecode.

    Raises
    ------
    MediaError
        If the file cannot be opened as media.
    """
    with open_input(path) as container:
        tc = _video_timecode(container)
        if tc is not None:
            try:
                return timecode_seconds(*tc)
            except ValueError:   # a malformed tag is no timecode
                return None
        ref = container.metadata.get("time_reference")
        if ref and container.streams.audio:
            try:
                samples = int(ref)
            except ValueError:
                return None
            if samples <= 0:   # written as 0 by tools that set no time: taken as no timecode
                return None
            rate = container.streams.audio[0].rate
            return samples / float(rate) if rate else None
    return None


def source_timecode(path: str | os.PathLike) -> str | None:
    """The start timecode label a video carries (``"01:00:00:00"``), or None when it has none.

    The editor shows positions from this label (``core.timecode``); the
    ``timecode`` tag of the first stream that has one, else of the container.

    Raises
    ------
    MediaError
        If the file cannot be opened as media.

    Examples
    --------
    >>> source_timecode("missing.mov")
    Traceback (most recent call last):
    ...
    vdub_studio.core.errors.MediaError: Media file not found: missing.mov.
    """
    with open_input(path) as container:
        tc = _video_timecode(container)
    return None if tc is None else str(tc[0]).strip()
