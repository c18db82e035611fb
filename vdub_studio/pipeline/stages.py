"""Cached pipeline stages over a project.

Each function here runs one stage of the method for an open
:class:`~vdub_studio.core.project.Project`, looking its result up in the
project's stage cache first. Keys combine the stage version, the content
hashes of the inputs and the parameters (see :mod:`vdub_studio.pipeline.cache`),
so a result is recomputed only when something it depends on changed.
"""

from __future__ import annotations

from pathlib import Path

from vdub_studio.capture import track as capture_track
from vdub_studio.core.performance import FaceTrack
from vdub_studio.core.progress import Progress, null_progress
from vdub_studio.core.project import Project
from vdub_studio.pipeline.cache import stage_key
from vdub_studio.pipeline.streams import prefetch

#: Bump when the capture stage's output changes for the same input (2: the speaking face among several;
#: 3: tracking on a square around each face, capture.region).
CAPTURE_VERSION = 3


def capture_key(project: Project, role: str) -> str:
    """Cache key of the face capture of ``role`` ("target" or "dubber")."""
    ref = project.target if role == "target" else project.dubber
    params = {"capture_stage": capture_track.STAGE_VERSION, "face": project.extra.get(f"{role}_face")}
    return stage_key("track_faces", CAPTURE_VERSION, inputs=[ref.sha256], params=params)


def track_path(project: Project, role: str) -> Path:
    """Where the captured track of ``role`` is kept (``arrays/``, not the disposable cache)."""
    return project.arrays_dir / f"{role}_track.{capture_key(project, role)}.npz"


def track_tag(project: Project, role: str) -> str:
    """What a kept track belongs to (role and capture key): a track of the other role is refused."""
    return f"{role}:{capture_key(project, role)}"


def load_track(project: Project, role: str) -> FaceTrack | None:
    """The kept track of ``role``, or None when there is none or it is damaged or not this role's
    (and for the dubber of an audio-driven project, which has no dubber clip)."""
    if role == "dubber" and project.dubber is None:
        return None
    path = track_path(project, role)
    if not path.is_file():
        return None
    try:
        return FaceTrack.load(path, tag=track_tag(project, role))
    except (OSError, ValueError):
        return None


def capture(project: Project, role: str, *, progress: Progress | None = None) -> FaceTrack:
    """The face track of the target or the dubber clip, captured once and kept.

    Parameters
    ----------
    project : Project
    role : {"target", "dubber"}
    progress : Progress, optional

    Returns
    -------
    FaceTrack

    Raises
    ------
    NoFaceError
        If the clip shows no face at all.
    """
    if role not in ("target", "dubber"):
        raise ValueError(f"role must be 'target' or 'dubber', got {role!r}")
    progress = progress or null_progress()
    path = track_path(project, role)
    if path.is_file():
        try:
            track = FaceTrack.load(path, tag=track_tag(project, role))
            progress.update(1.0, message=f"{role}: cached")
            return track
        except (OSError, ValueError):  # damaged, or not this role's: captured again (and replaced) below
            pass
    media = project.target_path() if role == "target" else project.dubber_path()
    face = project.extra.get(f"{role}_face")
    speaker: dict = {}
    track = capture_track.track_clip(media, face=tuple(face) if isinstance(face, list) else face, progress=progress,
                                     speech=None if face is not None else _speech(media), speaker=speaker,
                                     decode_ahead=prefetch)   # decoding overlaps tracking
    if speaker:
        project.extra[f"{role}_speaker"] = speaker   # which face spoke, and how clearly (saved with the project)
    else:
        project.extra.pop(f"{role}_speaker", None)
    for old in project.arrays_dir.glob(f"{role}_track.*.npz"):
        old.unlink(missing_ok=True)
    track.save(path, tag=track_tag(project, role))
    return track


def _speech(media: Path):
    """The clip's own dialogue loudness per frame (None without an audio track): it picks the speaking face."""
    from vdub_studio.capture.face_select import loudness_envelope
    from vdub_studio.core.errors import MediaError
    from vdub_studio.media import probe, read_audio

    info = probe(media)
    if not info.has_audio:
        return None
    try:
        samples, rate = read_audio(media, rate=16000)
    except MediaError:
        return None
    return loudness_envelope(samples, rate, fps=float(info.fps), n_frames=info.timeline_frames)
