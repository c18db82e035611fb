"""Cached pipeline stages over a project.

Each function here runs one stage of the method for an open
:class:`~vdub_studio.core.project.Project`, looking its result up in the
project's stage cache first. Keys combine the stage version, the content
hashes of the inputs and the parameters (see :mod:`vdub_studio.pipeline.cache`),
so a result is recomputed only when something it depends on changed.
"""

from __future__ import annotations

import json
from pathlib import Path

from vdub_studio.capture import track as capture_track
from vdub_studio.core.atomic import atomic_write_text
from vdub_studio.core.performance import FaceTrack
from vdub_studio.core.progress import Progress, null_progress
from vdub_studio.core.project import Project
from vdub_studio.core.errors import NoFaceError
from vdub_studio.media import probe
from vdub_studio.media.cuts import CutDetector
from vdub_studio.pipeline.cache import stage_key
from vdub_studio.pipeline.cuts import record_cuts
from vdub_studio.pipeline.streams import prefetch

#: Bump when the capture stage's output changes for the same input (2: the speaking face among several;
#: 3: tracking on a square around each face, capture.region; 4: the square's picture is its planes halved,
#: and the search's frame too, which moves landmarks on frames larger than 512 px by about 0.02 px).
CAPTURE_VERSION = 4


def capture_key(project: Project, role: str) -> str:
    """Cache key of the face capture of ``role`` ("target" or "dubber")."""
    ref = project.target if role == "target" else project.dubber
    params = {"capture_stage": capture_track.STAGE_VERSION, "face": project.face(role)}
    return stage_key("track_faces", CAPTURE_VERSION, inputs=[ref.sha256], params=params)


def track_path(project: Project, role: str) -> Path:
    """Where the captured track of ``role`` is kept (``arrays/``, not the disposable cache)."""
    return project.arrays_dir / f"{role}_track.{capture_key(project, role)}.npz"


def track_tag(project: Project, role: str) -> str:
    """What a kept track belongs to (role and capture key): a track of the other role is refused."""
    return f"{role}:{capture_key(project, role)}"


def speaker_path(project: Project, role: str) -> Path:
    """Where the capture keeps which face of several spoke in ``role``'s clip (beside its track)."""
    return project.arrays_dir / f"{role}_speaker.{capture_key(project, role)}.json"


def speaker_record(project: Project, role: str) -> dict | None:
    """Which face the capture of ``role`` chose as speaking, with every face's score (None: one face, or chosen).

    A computed result kept beside the track, not in the document; a project
    saved before it left the document (schema 2) still has it there, read then.
    """
    if role == "dubber" and project.dubber is None:
        return None
    try:
        return dict(json.loads(speaker_path(project, role).read_text()))
    except (OSError, ValueError, TypeError):
        old = project.legacy.get(f"{role}_speaker")
        return dict(old) if isinstance(old, dict) and old else None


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
    face = project.face(role)
    speaker: dict = {}
    # the clip's cuts are found in the same pass, on the decoding thread (docs/architecture.md, "Cuts")
    info = probe(media)
    cuts = CutDetector(float(info.fps), info.timeline_frames)

    def ahead(frames):
        return prefetch(_fed(frames, cuts))   # decoding (and the cut detector) overlaps tracking
    try:
        track = capture_track.track_clip(media, face=face, progress=progress,
                                         speech=None if face is not None else _speech(media), speaker=speaker,
                                         decode_ahead=ahead)
    except NoFaceError:
        if cuts.fed == info.timeline_frames:   # every frame was seen: where the clip cuts is known all the same
            record_cuts(project, role, cuts.cuts())
        raise
    if cuts.fed == info.timeline_frames:
        record_cuts(project, role, cuts.cuts())
    for old in [*project.arrays_dir.glob(f"{role}_track.*.npz"), *project.arrays_dir.glob(f"{role}_speaker.*.json")]:
        old.unlink(missing_ok=True)
    track.save(path, tag=track_tag(project, role))
    if speaker:   # which face spoke, and how clearly: kept beside the track it was chosen for
        atomic_write_text(speaker_path(project, role), json.dumps(speaker, default=str))
    return track


def _fed(frames, detector: CutDetector):
    """``frames`` passed on, each fed to ``detector`` first."""
    for t, frame in frames:
        detector.feed(t, frame)
        yield t, frame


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
