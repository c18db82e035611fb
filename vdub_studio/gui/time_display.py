"""How the editor shows and takes positions: SMPTE timecode, frame numbers or seconds.

Timecode starts at the target clip's own start timecode when it carries one
(:func:`vdub_studio.media.timecode.source_timecode`), else at 00:00:00:00.
Frame numbers count from 0, and the seconds shown are a frame's start, so the
last frame of a 3 s shot at 25 fps reads 2.960 s.
"""

from __future__ import annotations

from PySide6.QtWidgets import QInputDialog, QWidget

from vdub_studio.core.errors import VdubError
from vdub_studio.core.timecode import frame_to_timecode, parse_position
from vdub_studio.pipeline.burnin import start_frame

#: (id, menu text) of the time displays.
TIME_MODES = (("timecode", "Timecode"), ("frames", "Frames"), ("seconds", "Seconds"))


def start_frame_of(path) -> int:
    """The timecode label of a clip's first frame as a frame count (0 when it carries none or is unreadable)."""
    try:
        return start_frame(path)
    except (VdubError, ValueError, OSError):
        return 0


def format_frame(model, frame: int, mode: str) -> str:
    """``frame`` of the model's timeline in the display ``mode``."""
    if mode == "frames":
        return str(int(frame))
    if mode == "seconds":
        return f"{model.timebase.time_of(int(frame)):.3f} s"
    return frame_to_timecode(model.tc_start + int(frame), model.timebase.fps)


def format_seconds(model, t: float, mode: str) -> str:
    """A ruler label: the time ``t`` in the display ``mode`` (frames and timecode at the frame under ``t``)."""
    if mode == "seconds":
        return f"{t:.2f}"
    return format_frame(model, model.timebase.frame_at(t + 1e-6), mode)


def position_text(model, mode: str) -> str:
    """The status bar's position: where the playhead is and where the shot ends, in ``mode``."""
    n = model.timebase.n_frames
    here = model.frame
    if mode == "frames":
        return f"frame {here} (last {max(n - 1, 0)})"
    if mode == "seconds":
        return f"{model.timebase.time_of(here):.3f} s (last frame {model.timebase.time_of(max(n - 1, 0)):.3f} s)"
    return f"{format_frame(model, here, mode)}  frame {here}"


def ask_position(parent: QWidget, model, mode: str) -> int | None:
    """Go to (Ctrl+G): ask for a timecode, a frame number or seconds; the frame, or None if cancelled."""
    text, ok = QInputDialog.getText(parent, "Go to", "Timecode (HH:MM:SS:FF), frame number, or seconds (2.5s):",
                                    text=format_frame(model, model.frame, mode))
    if not ok:
        return None
    return parse_position(text, model.timebase.fps, start_frame=model.tc_start)
