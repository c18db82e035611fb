"""Lossless intermediates: a frame range of a clip copied to FFV1 (RGB) in Matroska.

A part of a clip that is processed as a shot of its own (the shots of a clip
with a cut) must decode to exactly the frames of the original: FFV1 on ``bgr0``
is lossless for 8-bit RGB, so ``iter_frames`` of the copy gives the original's
decoded frames bit for bit. The copy is written atomically.
"""

from __future__ import annotations

import os
from pathlib import Path

import av

from vdub_studio.core.atomic import atomic_path
from vdub_studio.core.errors import MediaError
from vdub_studio.core.progress import Progress, null_progress


def copy_range_lossless(src: str | os.PathLike, dst: str | os.PathLike, start: int, stop: int, *,
                        progress: Progress | None = None) -> Path:
    """Copy timeline frames ``[start, stop)`` of ``src`` into ``dst`` (FFV1 ``.mkv``, no audio), at its rate.

    Raises
    ------
    MediaError
        If ``src`` cannot be decoded or ``dst`` written, or the range is empty.
    """
    from vdub_studio.media.decode import iter_frames
    from vdub_studio.media.probe import probe

    info = probe(src)
    stop = min(int(stop), info.timeline_frames)
    if not 0 <= int(start) < stop:
        raise MediaError(f"frames {start}:{stop} are not in {Path(src).name} (0:{info.timeline_frames})")
    width, height = info.display_size
    dst = Path(dst)
    try:
        with atomic_path(dst, suffix=".mkv") as tmp:
            with av.open(str(tmp), "w", format="matroska") as out:
                vs = out.add_stream("ffv1", rate=info.fps)
                vs.width, vs.height, vs.pix_fmt = width, height, "bgr0"
                for t, rgb in iter_frames(src, start=start, stop=stop, progress=progress or null_progress()):
                    frame = av.VideoFrame.from_ndarray(rgb, format="rgb24").reformat(format="bgr0")
                    frame.pts = t - start
                    for packet in vs.encode(frame):
                        out.mux(packet)
                for packet in vs.encode(None):
                    out.mux(packet)
    except av.FFmpegError as exc:
        raise MediaError(f"cannot write {dst}: {exc.strerror or exc}") from None
    except OSError as exc:
        raise MediaError(f"cannot write {dst}: {exc.strerror or exc}") from None
    return dst
