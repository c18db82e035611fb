"""The picture benchmarks' material: a shared face clip placed into a larger black frame.

One definition for ``bench picture`` and ``bench long-shot`` (:mod:`vdub_studio.bench.picture`,
:mod:`vdub_studio.bench.picture_long`), so that neither imports the other.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

from vdub_studio.core.errors import MediaError

#: The actor's and the dubber's shared clips.
TARGET = "sadtalker_WDA_KatieHill_000.mp4"
DUBBER = "sadtalker_WDA_AlexandriaOcasioCortez_000.mp4"
#: Side of the face clip inside the 1080p frame, and the frame.
PLACED = 700
FRAME_1080P = (1920, 1080)


def make_placed_clip(clip: Path, out: Path, *, side: int = PLACED, frame: tuple[int, int] = FRAME_1080P,
                     seconds: float | None = None) -> Path:
    """Write ``clip`` scaled to ``side`` x ``side`` and centred in a black ``frame`` (audio copied).

    ``seconds`` keeps only the clip's beginning.
    """
    w, h = frame
    x, y = (w - side) // 2, (h - side) // 2
    cut = [] if seconds is None else ["-t", f"{float(seconds):.3f}"]
    cmd = ["ffmpeg", "-nostdin", "-hide_banner", "-loglevel", "error", "-y", "-i", str(clip), *cut,
           "-vf", f"scale={side}:{side}:flags=bicubic,pad={w}:{h}:{x}:{y}", "-c:v", "libx264", "-crf", "12",
           "-preset", "fast", "-pix_fmt", "yuv420p", "-c:a", "copy", str(out)]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        tail = (proc.stderr.strip().splitlines() or ["?"])[-1]
        raise MediaError(f"ffmpeg could not make the {w}x{h} test shot: {tail}")
    return out
