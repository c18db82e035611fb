"""SMPTE timecode of frames on the target timeline: ``HH:MM:SS:FF``, drop-frame where the rate needs it.

The arithmetic is OpenTimelineIO's (``opentime.to_timecode`` / ``from_timecode``); this module
adds what the editor needs around it: the default drop-frame choice, checked
fields and what Go to accepts.

A timecode counts whole frames at the *nominal* rate (25 for 25 fps, 30 for
29.97). At 29.97 and 59.94 fps the count drifts from the clock by 3.6 s an
hour, so SMPTE drop-frame timecode skips the labels ``;00`` and ``;01``
(``;00``-``;03`` at 59.94) at the start of every minute except each tenth;
its separator before the frames is ``;``. No frames are dropped, only labels.

A clip that carries a start timecode (the ``timecode`` tag FFmpeg reads from a
``tmcd`` track or the container) is shown from that label; otherwise frame 0
is ``00:00:00:00``.
"""

from __future__ import annotations

import re
from fractions import Fraction

_TC = re.compile(r"^\s*(\d{1,2})[:.](\d{1,2})[:.](\d{1,2})([:;.])(\d{1,3})\s*$")


def nominal_rate(fps: float | Fraction) -> int:
    """The whole frame count of one timecode second (30 for 29.97).

    Examples
    --------
    >>> nominal_rate(Fraction(30000, 1001)), nominal_rate(25)
    (30, 25)
    """
    return max(int(round(float(fps))), 1)


def is_drop_frame_rate(fps: float | Fraction) -> bool:
    """Whether SMPTE drop-frame counting applies (29.97 and 59.94 fps)."""
    f = float(fps)
    return any(abs(f - r * 1000 / 1001) < 1e-3 for r in (30, 60))


def _rate(fps: float | Fraction) -> float:
    return float(Fraction(fps).limit_denominator(100000))


def frame_to_timecode(frame: int, fps: float | Fraction, *, drop_frame: bool | None = None) -> str:
    """The timecode label of ``frame`` (a frame count from 00:00:00:00), by OpenTimelineIO.

    Parameters
    ----------
    frame : int
        Frames since timecode zero (a clip's start label plus its frame index).
    fps : float or Fraction
        The timeline's rate.
    drop_frame : bool, optional
        Drop-frame labels (default: when the rate is 29.97 or 59.94).

    Returns
    -------
    str
        ``HH:MM:SS:FF``, or ``HH:MM:SS;FF`` in drop-frame.

    Examples
    --------
    >>> frame_to_timecode(74, 25)
    '00:00:02:24'
    >>> frame_to_timecode(1800, Fraction(30000, 1001))
    '00:01:00;02'
    """
    from opentimelineio import opentime

    if frame < 0:
        raise ValueError(f"frame must be >= 0, got {frame}")
    rate = _rate(fps)
    df = is_drop_frame_rate(fps) if drop_frame is None else bool(drop_frame)
    return opentime.to_timecode(opentime.RationalTime(int(frame), rate), rate, df and is_drop_frame_rate(fps))


def timecode_to_frame(text: str, fps: float | Fraction) -> int:
    """The frame count of a timecode label (the inverse of :func:`frame_to_timecode`).

    ``;`` before the frames means drop-frame, ``:`` non-drop (SMPTE's convention).

    Raises
    ------
    ValueError
        If ``text`` is not ``HH:MM:SS:FF`` or a field is out of range.

    Examples
    --------
    >>> timecode_to_frame("00:00:02:24", 25)
    74
    >>> timecode_to_frame("00:01:00;02", Fraction(30000, 1001))
    1800
    """
    from opentimelineio import opentime

    m = _TC.match(text or "")
    if m is None:
        raise ValueError(f"{text!r} is not a timecode (HH:MM:SS:FF)")
    if int(m[2]) > 59 or int(m[3]) > 59 or int(m[5]) >= nominal_rate(fps):
        raise ValueError(f"{text!r} is not a valid timecode at {float(fps):g} fps")
    label = f"{int(m[1]):02d}:{int(m[2]):02d}:{int(m[3]):02d}{';' if m[4] == ';' else ':'}{int(m[5]):02d}"
    try:
        return int(round(opentime.from_timecode(label, _rate(fps)).value))
    except ValueError as exc:
        raise ValueError(f"{text!r} is not a valid timecode at {float(fps):g} fps ({exc})") from None


def parse_position(text: str, fps: float | Fraction, *, start_frame: int = 0) -> int:
    """A frame index from what an editor types into Go to: a timecode, a frame number or seconds.

    ``01:00:02:05`` is a timecode label (``start_frame`` is the label of
    frame 0, the clip's start timecode), ``123`` a frame index and ``2.5s``
    seconds from the start.

    Raises
    ------
    ValueError
        If ``text`` is none of these.

    Examples
    --------
    >>> parse_position("00:00:01:05", 25), parse_position("30", 25), parse_position("1.2s", 25)
    (30, 30, 30)
    """
    t = (text or "").strip().lower()
    if _TC.match(t):
        return timecode_to_frame(t, fps) - int(start_frame)
    if re.fullmatch(r"\d+", t):
        return int(t)
    m = re.fullmatch(r"(\d+(?:\.\d*)?|\.\d+)\s*s(ec(onds?)?)?", t)
    if m:
        return int(float(m[1]) * float(fps) + 1e-6)
    raise ValueError(f"{text!r} is not a timecode (HH:MM:SS:FF), a frame number or seconds (2.5s)")
