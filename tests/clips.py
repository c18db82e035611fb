"""Small clips the tests write themselves (derived material, never committed)."""

from __future__ import annotations

import av
import numpy as np


def write_clip(path, timecode: str | None = None, fmt: str = "mov", n: int = 5) -> None:
    """An ``n``-frame 64x48 H.264 clip at 25 fps; with ``timecode`` the muxer writes a tmcd track starting there."""
    out = av.open(str(path), "w", format=fmt)
    if timecode:
        out.metadata["timecode"] = timecode
    s = out.add_stream("libx264", rate=25)
    s.width, s.height, s.pix_fmt = 64, 48, "yuv420p"
    for i in range(n):
        frame = av.VideoFrame.from_ndarray(np.full((48, 64, 3), (i * 40) % 256, np.uint8), format="rgb24")
        for p in s.encode(frame):
            out.mux(p)
    for p in s.encode():
        out.mux(p)
    out.close()
