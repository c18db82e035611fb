"""Checks the new-project form runs before it closes, so a bad file is said in the form, not after.

Each check opens the file the way the pipeline will (a probe of the video, the
first chunk of the audio) and returns one sentence, or "" when the file is
usable. Nothing is written: the project folder is created only after every
check passed.
"""

from __future__ import annotations

from pathlib import Path

from vdub_studio.core.errors import VdubError
from vdub_studio.media.audio import iter_audio
from vdub_studio.media.probe import probe


def video_problem(path: str | Path, what: str) -> str:
    """Why ``path`` cannot be the ``what`` video ("" when it can)."""
    p = Path(path)
    if not p.is_file():
        return f"{what.capitalize()} {p} does not exist." if not p.exists() else f"{what.capitalize()} {p} is a folder."
    try:
        info = probe(p)
    except VdubError as exc:
        return f"{what.capitalize()}: {exc}"
    if not getattr(info, "n_frames", 1):
        return f"{what.capitalize()} {p.name} has no frames."
    return ""


def audio_problem(path: str | Path) -> str:
    """Why ``path`` cannot be the dub audio ("" when its first audio can be decoded)."""
    p = Path(path)
    if not p.is_file():
        return f"The dub audio {p} does not exist."
    try:
        chunks = iter_audio(p, channels=1)
        first = next(chunks, None)
        chunks.close()
    except VdubError as exc:
        return f"The dub audio: {exc}"
    if first is None:
        return f"The dub audio {p.name} has no sound in it."
    return ""
