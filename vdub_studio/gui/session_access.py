"""The dub as the editor's tiers and transport use it: on the target timeline.

Both read the :class:`~vdub_studio.pipeline.editing.EditingSession` and place
what it holds on the target's clock (the dub's sample 0 at
``session.dub_start()``); an audio file that cannot be read leaves the audio
tiers empty rather than the window unopened.
"""

from __future__ import annotations

import numpy as np

from vdub_studio.core.errors import VdubError
from vdub_studio.pipeline.editing import EditingSession, Segment, shift_segments


def shift_samples(samples: np.ndarray, rate: int, offset_s: float) -> np.ndarray:
    """Delay (``offset_s`` > 0, silence first) or advance (< 0, start cut) mono samples."""
    k = int(round(abs(offset_s) * rate))
    if k == 0:
        return samples
    if offset_s > 0:
        return np.concatenate([np.zeros(k, samples.dtype), samples])
    return samples[k:]


def session_audio(session: EditingSession, *, problems: list[str] | None = None) -> tuple[np.ndarray | None, int]:
    """The dubbed audio as mono float32 on the target timeline and its rate, or (None, 16000).

    Every tier and the transport use that clock, as the export plays it. Why
    the audio could not be read is appended to ``problems`` when given.
    """
    try:
        samples, rate = session.dub_audio()
    except (OSError, VdubError) as exc:  # a missing or unreadable audio track leaves the audio tiers empty
        if problems is not None:
            problems.append(str(exc) or type(exc).__name__)
        return None, 16000
    samples = np.asarray(samples, dtype=np.float32)
    if samples.ndim > 1:
        samples = samples.mean(axis=1)
    return shift_samples(samples, int(rate), session.dub_start()), int(rate)


def session_alignment(session: EditingSession) -> tuple[list[Segment], list[Segment]]:
    """Word and phone segments of the dub on the target timeline (empty until the speech analysis ran)."""
    al = session.alignment
    if al is None:
        return [], []
    off = session.dub_start()
    return shift_segments(al.words, off), shift_segments(al.phones, off)
