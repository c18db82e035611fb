"""Face choices as the command line takes them (``--target-face``, ``reel set-face``)."""

from __future__ import annotations

from vdub_studio.core.errors import VdubError


def parse_face(text: str | None):
    """A face choice typed on the command line: N (from the left, from 0) or X,Y (a pixel); None stays None."""
    if text is None:
        return None
    try:
        parts = [float(p) for p in text.split(",")]
    except ValueError:
        raise VdubError(f"a face is chosen by N or X,Y (pixels), got {text!r}") from None
    if len(parts) == 1 and parts[0] >= 0 and parts[0].is_integer():
        return int(parts[0])
    if len(parts) == 2:
        return (parts[0], parts[1])
    raise VdubError(f"a face is chosen by N or X,Y (pixels), got {text!r}")
