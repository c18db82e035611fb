"""Opening media files with PyAV, turning its failures into one-line :class:`MediaError` s."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import av

from vdub_studio.core.errors import MediaError

#: Codec threads used for decoding and encoding unless a caller asks otherwise.
#: ``0`` lets FFmpeg pick (one per core); the ``io`` benchmark pins it for both sides.
DEFAULT_THREADS = 0
#: The environment variable holding a process's decoder thread budget (a positive integer). A reel
#: batch sets it for its Ray workers, which share the machine's cores (docs/reels.md, "Batch").
THREADS_ENV = "VDUB_THREADS"

#: FFmpeg demuxers that accept plain text and would "decode" it as pictures.
_TEXT_FORMATS = {"tty", "ansi", "bin", "xbin", "idf", "adf"}


def check_input(path: str | os.PathLike) -> Path:
    """Return ``path`` as a :class:`Path`, raising :class:`MediaError` if it is not a readable file."""
    p = Path(path)
    try:
        st = os.stat(p)
    except FileNotFoundError:
        raise MediaError(f"Media file not found: {p}.") from None
    except OSError as exc:
        raise MediaError(f"Cannot read media file {p}: {exc.strerror or exc}.") from None
    if stat.S_ISDIR(st.st_mode):
        raise MediaError(f"{p} is a folder, not a media file.")
    if stat.S_ISFIFO(st.st_mode) or stat.S_ISSOCK(st.st_mode):
        raise MediaError(f"{p} is a pipe, not a media file: media must be a file on disk (it is read more than once).")
    if not stat.S_ISREG(st.st_mode):
        raise MediaError(f"{p} is a device, not a media file.")
    if not os.access(p, os.R_OK):
        raise MediaError(f"Media file {p} is not readable (permission denied).")
    return p


def open_input(path: str | os.PathLike) -> av.container.InputContainer:
    """Open ``path`` for reading; a missing or non-media file raises :class:`MediaError`."""
    p = check_input(path)
    try:
        container = av.open(str(p), mode="r")
    except (av.error.InvalidDataError, av.error.EOFError):
        raise MediaError(f"{p} is not a media file FFmpeg can read.") from None
    except av.FFmpegError as exc:
        raise MediaError(f"Cannot open media file {p}: {exc.strerror or exc}.") from None
    if set(container.format.name.split(",")) & _TEXT_FORMATS:
        container.close()
        raise MediaError(f"{p} is a text file, not a media file.")
    return container


def video_stream(container: av.container.InputContainer, path: str | os.PathLike) -> av.video.stream.VideoStream:
    """The first video stream of ``container`` (cover art excluded), or :class:`MediaError`."""
    for stream in container.streams.video:
        if not stream.disposition & av.stream.Disposition.attached_pic:
            return stream
    raise MediaError(f"{Path(path)} has no video stream.")


def decode_threads() -> int:
    """The decoder threads of this process when a caller does not say: its budget (:data:`THREADS_ENV`), else 0.

    The budget limits decoding only: an encoder's output depends on its thread
    count, and a shot rendered on a worker must equal the one rendered here.
    """
    try:
        return max(int(os.environ.get(THREADS_ENV, "")), 0)
    except ValueError:
        return DEFAULT_THREADS


def set_threads(stream: av.stream.Stream, threads: int | None) -> None:
    """Let FFmpeg decode ``stream`` with frame and slice threads, ``threads`` of them (0 = auto)."""
    cc = stream.codec_context
    cc.thread_type = "AUTO"
    cc.thread_count = decode_threads() if threads is None else int(threads)
