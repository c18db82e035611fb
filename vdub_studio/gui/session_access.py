"""Reading what a pipeline Session has computed, tolerating what it has not computed yet.

The Session grows with the pipeline (curves, alignment and retrieval land
later than tracks and audio); the views ask through these helpers and show
an empty tier rather than fail.
"""

from __future__ import annotations

import numpy as np


def session_audio(session) -> tuple[np.ndarray | None, int]:
    """The dubbed audio as mono float32 and its rate, or (None, 16000)."""
    a = getattr(session, "dub_audio", None)
    try:
        value = a() if callable(a) else a
    except Exception:  # a missing or unreadable audio track leaves the audio tiers empty
        return None, 16000
    if value is None:
        return None, 16000
    if isinstance(value, tuple):
        samples, rate = value
    else:
        samples, rate = getattr(value, "samples", None), getattr(value, "rate", None) or 16000
    if samples is None:
        return None, 16000
    samples = np.asarray(samples, dtype=np.float32)
    if samples.ndim > 1:
        samples = samples.mean(axis=1)
    return samples, int(rate)


def session_tracks(session) -> dict:
    """``{"target": FaceTrack|None, "dubber": FaceTrack|None}``."""
    return {"target": getattr(session, "target_track", None), "dubber": getattr(session, "dubber_track", None)}


def session_alignment(session) -> tuple[list, list]:
    """Word and phone segments of the dub (empty until speech analysis ran)."""
    al = getattr(session, "alignment", None)
    if al is None:
        return [], []
    return list(getattr(al, "words", ()) or ()), list(getattr(al, "phones", ()) or ())


def source_frame(session, role: str, t: int) -> np.ndarray | None:
    """Frame ``t`` of "target", or the dubber frame shown at target frame ``t``."""
    fn = getattr(session, "source_frame", None)
    return None if fn is None else fn(role, t)
