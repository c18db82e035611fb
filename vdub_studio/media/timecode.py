"""The start timecode a media file carries, read with PyAV (Qt-free).

FFmpeg exposes a QuickTime/MP4 ``tmcd`` track, an MXF or MPEG-TS start
timecode as the metadata tag ``timecode`` of a stream or of the container;
most phone and web clips carry none.
"""

from __future__ import annotations

import os

from vdub_studio.core.errors import MediaError
from vdub_studio.media._container import open_input


def source_timecode(path: str | os.PathLike) -> str | None:
    """The start timecode label of ``path`` (``"01:00:00:00"``), or None when it has none.

    Parameters
    ----------
    path : path-like
        A media file.

    Returns
    -------
    str or None
        The ``timecode`` tag of the first stream that has one (video first),
        else of the container.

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
    container = open_input(path)
    try:
        streams = sorted(container.streams, key=lambda s: s.type != "video")
        for holder in (*streams, container):
            tc = (holder.metadata or {}).get("timecode")
            if tc:
                return str(tc).strip()
        return None
    finally:
        container.close()


__all__ = ["MediaError", "source_timecode"]
