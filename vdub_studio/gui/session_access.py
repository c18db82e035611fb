"""Reading what a pipeline Session has computed, tolerating what it has not computed yet.

The Session grows with the pipeline (curves, alignment and retrieval land
later than tracks and audio); the views ask through these helpers and show
an empty tier rather than fail.
"""

from __future__ import annotations

import numpy as np


def dub_offset(session) -> float:
    """Where the dub starts on the target timeline (seconds): a stem never moves; without one, the dubber's offset."""
    project = session.project
    try:
        from vdub_studio.pipeline.dub import dub_start

        return float(dub_start(project))
    except ImportError:
        return float(project.params.dubber_offset_s or 0.0)


def shift_samples(samples: np.ndarray, rate: int, offset_s: float) -> np.ndarray:
    """Delay (``offset_s`` > 0, silence first) or advance (< 0, start cut) mono samples."""
    k = int(round(abs(offset_s) * rate))
    if k == 0:
        return samples
    if offset_s > 0:
        return np.concatenate([np.zeros(k, samples.dtype), samples])
    return samples[k:]


def session_audio(session, *, on_target: bool = True,
                  problems: list[str] | None = None) -> tuple[np.ndarray | None, int]:
    """The dubbed audio as mono float32 and its rate, or (None, 16000).

    With ``on_target`` the samples are placed on the target timeline (shifted
    by the dubber offset), as the export plays them; every tier and the
    transport use that clock. Why the audio could not be read is appended to
    ``problems`` when given.
    """
    a = getattr(session, "dub_audio", None)
    try:
        value = a() if callable(a) else a
    except Exception as exc:  # a missing or unreadable audio track leaves the audio tiers empty
        if problems is not None:
            problems.append(str(exc) or type(exc).__name__)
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
    if on_target:
        samples = shift_samples(samples, int(rate), dub_offset(session))
    return samples, int(rate)


def session_tracks(session) -> dict:
    """``{"target": FaceTrack|None, "dubber": FaceTrack|None}``."""
    return {"target": getattr(session, "target_track", None), "dubber": getattr(session, "dubber_track", None)}


def shift_segments(segments, offset_s: float) -> list[tuple[float, float, str]]:
    """Segments (objects with start/end/label or tuples) moved by ``offset_s``, as tuples."""
    out = []
    for s in segments or ():
        a, b, lab = (s[0], s[1], s[2]) if isinstance(s, (tuple, list)) else (s.start, s.end, s.label)
        out.append((float(a) + offset_s, float(b) + offset_s, str(lab)))
    return out


def session_alignment(session) -> tuple[list, list]:
    """Word and phone segments of the dub on the target timeline (empty until speech analysis ran)."""
    al = getattr(session, "alignment", None)
    if al is None:
        return [], []
    off = dub_offset(session)
    return (shift_segments(getattr(al, "words", ()), off), shift_segments(getattr(al, "phones", ()), off))


def source_frame(session, role: str, t: int) -> np.ndarray | None:
    """Frame ``t`` of "target", or the dubber frame shown at target frame ``t``."""
    fn = getattr(session, "source_frame", None)
    return None if fn is None else fn(role, t)


def motion_tables(motion) -> dict | None:
    """Curves, i(t) and energy terms of a pipeline ``MotionResult`` as the curves panel reads them."""
    if motion is None:
        return None
    tr = motion.transfer
    out = {"names": tuple(tr.names), "raw": tr.raw, "corrected": tr.corrected,
           "final": np.asarray(motion.final_weights)}
    r = getattr(motion, "retrieval", None)
    if r is not None:
        out["index"] = np.asarray(r.indices)
        out["energy"] = {"d_b": np.asarray(r.d_b), "d_m": np.asarray(r.d_m), "d_f": np.asarray(r.d_f)}
    return out


def motion_alignment(motion, project=None) -> tuple[list, list]:
    """Words and phones of the motion's alignment on the target timeline.

    The renderer's motion is rebuilt without speech detection, so its
    alignment is None; the analysis left the alignment in the stage cache,
    which is read then (never computed here, so no GIL-heavy alignment runs
    in the GUI process).
    """
    al = getattr(motion, "alignment", None)
    if al is None and project is not None:
        from vdub_studio.pipeline.motion import cached_alignment

        al = cached_alignment(project)
    if al is None:
        return [], []
    off = float(getattr(motion, "dub_start_s", getattr(motion, "offset_s", 0.0)))   # the dub's own clock
    return shift_segments(al.words, off), shift_segments(al.phones, off)
