"""Building a reel: shots from the timeline or the cuts, takes placed on the stem, the speaking face per shot.

``vdub-studio reel new`` (docs/reels.md) turns one picture, its conformed dub
stem and the dubber's takes into a reel folder (:mod:`vdub_studio.core.reel`):

1. the shots: the clips of the editorial timeline's first video track, read
   through OpenTimelineIO (``.otio`` natively, CMX 3600 ``.edl`` through its
   adapter), or the picture's hard cuts (:func:`~vdub_studio.media.cuts.detect_cuts`);
2. each take placed on the stem by its own audio
   (:func:`~vdub_studio.media.audio_match.match_audio`, checked as ``dub`` checks
   a take: :func:`~vdub_studio.pipeline.timing.check_match`); a take that is not
   in the stem, or lies where no shot is, is listed and does not stop the reel;
3. per shot: its frames copied losslessly (``media/``), the take that covers
   most of it, whether the stem holds dub speech in its range, which face
   speaks (:func:`~vdub_studio.capture.speaker.speaking_face` against the
   loudness of the picture's own dialogue), and a shot project in today's
   format (``shots/NAME.vdub``) placed on the reel's timeline. A shot without
   a face or without dub speech is skipped with the reason.

The reel is built under a temporary name beside its destination and renamed
when complete: a failed or cancelled run leaves nothing behind, and an existing
reel is replaced only with ``overwrite``.
"""

from __future__ import annotations

import contextlib
import os
import shutil
from dataclasses import dataclass, replace
from fractions import Fraction
from pathlib import Path

import numpy as np

from vdub_studio.core.errors import MediaError, VdubError
from vdub_studio.core.progress import Progress, null_progress
from vdub_studio.core.project import MediaRef, Project
from vdub_studio.core.reel import REEL_ENTRIES, REEL_FILE, SUFFIX, Reel, Shot, ShotStatus, Take
from vdub_studio.core.safety import CreatedPaths, Output, OutputError, check_name_length, check_not_source, same_path

#: Least dub speech (seconds, by :func:`~vdub_studio.speech.events.speech_activity`) for a shot to be dubbed.
MIN_SPEECH_S = 0.3
#: Least part of a shot a take must cover to drive it (a take's tail in the next shot does not).
MIN_TAKE_COVER = 0.5
#: Timeline suffixes and the OpenTimelineIO adapter that reads each.
TIMELINE_ADAPTERS = {".otio": "otio_json", ".edl": "cmx_3600"}


@dataclass(frozen=True)
class TimelineShot:
    """A shot as the timeline or the cut detector gives it: picture frames ``[start, stop)``."""

    start: int
    stop: int
    source_in: str = ""
    source_name: str = ""


def _step(step, label):
    return step(label) if step is not None else contextlib.nullcontext(null_progress())


def read_timeline(path: Path, *, fps: Fraction, frames: int, start_timecode: str = "00:00:00:00") -> list[TimelineShot]:
    """The shots of an editorial timeline, as frame ranges of the picture it was conformed to.

    The clips of the first video track are the shots, in record order; gaps
    between them are not shots. A clip's record position is its place in the
    track, moved by the timeline's start (an EDL's first record timecode, which
    the CMX 3600 adapter keeps as the track's start; an OTIO timeline's global
    start time) less the picture's start timecode.

    Parameters
    ----------
    path : Path
        ``.otio`` (OpenTimelineIO's own format) or ``.edl`` (CMX 3600, through its adapter).
    fps : Fraction
        The picture's rate (an EDL carries none).
    frames : int
        The picture's length: every shot must lie inside it.
    start_timecode : str
        The picture's start timecode.

    Raises
    ------
    VdubError
        If the file cannot be read, holds no video clip, or a clip lies outside the picture.
    """
    import opentimelineio as otio

    from vdub_studio.core.timecode import timecode_to_frame

    adapter = TIMELINE_ADAPTERS.get(path.suffix.lower())
    if adapter is None:
        raise VdubError(f"--timeline {path.name}: read .otio or .edl (CMX 3600) timelines, got {path.suffix or 'no suffix'}")
    if not path.is_file():
        raise VdubError(f"--timeline {path} not found")
    rate = float(fps)
    try:
        kw = {"rate": rate} if adapter == "cmx_3600" else {}
        tl = otio.adapters.read_from_file(str(path), adapter_name=adapter, **kw)
    except Exception as exc:  # noqa: BLE001 - OTIO's adapters raise many kinds; all mean "cannot read"
        raise VdubError(f"cannot read the timeline {path.name}: {' '.join(str(exc).split())[:200]}") from None
    tracks = list(tl.video_tracks()) if hasattr(tl, "video_tracks") else []
    if not tracks:
        raise VdubError(f"the timeline {path.name} has no video track")
    track = tracks[0]
    shift = 0
    if track.source_range is not None:  # CMX 3600: the first event's record timecode, kept as the track's start
        shift = -int(round(track.source_range.start_time.rescaled_to(rate).value)) - timecode_to_frame(start_timecode, fps)
    elif tl.global_start_time is not None:
        shift = int(round(tl.global_start_time.rescaled_to(rate).value)) - timecode_to_frame(start_timecode, fps)
    shots = []
    for clip in track.find_clips():
        rng = clip.range_in_parent()
        a = int(round(rng.start_time.rescaled_to(rate).value)) + shift
        b = a + int(round(rng.duration.rescaled_to(rate).value))
        if b <= a:
            continue
        if a < 0 or b > frames:
            raise VdubError(f"the timeline {path.name} places clip {clip.name!r} at frames {a}-{b - 1}, outside the "
                            f"picture's {frames} frames: is it the timeline of this picture (and does the picture carry its start "
                           "timecode)?")
        src = clip.source_range.start_time if clip.source_range is not None else None
        source_in = otio.opentime.to_timecode(src.rescaled_to(rate), rate) if src is not None else ""
        shots.append(TimelineShot(a, b, source_in, clip.name or ""))
    if not shots:
        raise VdubError(f"the timeline {path.name} has no clip on its first video track")
    shots.sort(key=lambda s: s.start)
    for s, t in zip(shots, shots[1:]):
        if t.start < s.stop:
            raise VdubError(f"the timeline {path.name} has overlapping clips at frame {t.start}")
    return shots


def shots_from_cuts(picture: Path, frames: int, *, progress: Progress | None = None) -> list[TimelineShot]:
    """The picture's shots between its hard cuts (:func:`~vdub_studio.media.cuts.detect_cuts`)."""
    from vdub_studio.media.cuts import detect_cuts
    from vdub_studio.pipeline.shots import parts_of

    return [TimelineShot(a, b) for a, b in parts_of(detect_cuts(picture, progress=progress), frames)]


def place_takes(takes: list[Path], stem: np.ndarray, rate: int, folder: Path) -> list[Take]:
    """Each take placed on the stem by its own audio; one not found is kept with the reason in ``note``."""
    from vdub_studio.media import probe, read_audio
    from vdub_studio.media.audio_match import match_audio
    from vdub_studio.pipeline.timing import MIN_MATCH, MIN_MATCH_MARGIN

    out, names = [], set()
    for path in takes:
        name = base = path.stem
        i = 2
        while name in names:
            name, i = f"{base}_{i}", i + 1
        names.add(name)
        ref = MediaRef.of(path, folder)
        if not probe(path).has_audio:
            out.append(Take(name, ref, note="the take has no audio to place it by"))
            continue
        samples, _ = read_audio(path, rate=rate, mono=True)
        if samples.size == 0:
            out.append(Take(name, ref, note="the take's audio is empty"))
            continue
        m = match_audio(samples, stem, rate)
        conf = round(float(m.confidence), 4)
        if m.confidence < MIN_MATCH:   # the thresholds of a single dub's take (pipeline/timing.py)
            out.append(Take(name, ref, confidence=conf, note=f"its audio is not in the stem (best correlation "
                                                             f"{m.confidence:.2f}, needs {MIN_MATCH})"))
            continue
        if m.confidence < MIN_MATCH_MARGIN * m.runner_up:
            out.append(Take(name, ref, confidence=conf, note=f"its audio fits two places in the stem (correlation "
                                                             f"{m.confidence:.2f} and {m.runner_up:.2f})"))
            continue
        out.append(Take(name, ref, offset_samples=int(m.lag), rate=int(rate), confidence=round(float(m.confidence), 4)))
    return out


def take_spans(takes: list[Take], *, stem_start_s: float, durations: dict[str, float]) -> dict[str, tuple[float, float]]:
    """Where each placed take lies on the picture's timeline, in seconds ``(start, end)``."""
    return {t.name: (stem_start_s + t.start_s(), stem_start_s + t.start_s() + durations[t.name])
            for t in takes if t.placed}


def assign_takes(shots: list[TimelineShot], spans: dict[str, tuple[float, float]], fps: Fraction) -> list[str | None]:
    """Per shot, the take that covers most of it, if it covers at least :data:`MIN_TAKE_COVER` of it (else None).

    Examples
    --------
    >>> assign_takes([TimelineShot(0, 25), TimelineShot(25, 50), TimelineShot(50, 75)],
    ...              {"a": (0.1, 0.9), "b": (0.8, 2.1)}, Fraction(25))
    ['a', 'b', None]
    """
    out = []
    for s in shots:
        a, b = s.start / float(fps), s.stop / float(fps)
        best, cover = None, MIN_TAKE_COVER * (b - a)
        for name, (t0, t1) in spans.items():
            c = min(b, t1) - max(a, t0)
            if c > cover:
                best, cover = name, c
        out.append(best)
    return out


def dub_speech_s(stem: np.ndarray, rate: int, active: np.ndarray, hop_s: float, a_s: float, b_s: float) -> float:
    """Seconds of dub speech in ``[a_s, b_s)`` of the stem's timeline, from its activity ``active`` (one per hop)."""
    i, j = max(int(np.floor(a_s / hop_s)), 0), min(int(np.ceil(b_s / hop_s)), len(active))
    return float(active[i:j].sum()) * hop_s if j > i else 0.0


def _stem_activity(stem: np.ndarray, rate: int, hop_s: float = 0.01) -> np.ndarray:
    """Whether the stem holds speech at every ``hop_s`` (energy within 25 dB of its loud part)."""
    from vdub_studio.speech.events import speech_activity

    times = np.arange(int(np.ceil(len(stem) / rate / hop_s))) * hop_s
    if times.size == 0:
        return np.zeros(0, bool)
    return np.asarray(speech_activity(stem, rate, times), bool)


def _dialogue(picture: Path) -> tuple[np.ndarray, int] | None:
    """The picture's own dialogue (16 kHz mono), or None when it has no audio."""
    from vdub_studio.media import probe, read_audio

    return read_audio(picture, rate=16000) if probe(picture).has_audio else None


def _dialogue_loudness(dialogue: tuple[np.ndarray, int] | None, a: int, b: int, fps: Fraction) -> np.ndarray | None:
    """The loudness of the picture's dialogue per frame of ``[a, b)`` (None: no audio, or silence there).

    The same envelope a shot's own capture scores its faces against
    (:func:`~vdub_studio.capture.face_select.loudness_envelope`, see ``capture/speaker.py``).
    """
    from vdub_studio.capture.face_select import loudness_envelope

    if dialogue is None:
        return None
    samples, rate = dialogue
    i0, i1 = int(round(a * rate / fps)), int(round(b * rate / fps))
    seg = samples[i0:i1]
    if seg.size == 0 or not np.any(seg):
        return None
    return loudness_envelope(seg, rate, fps=float(fps), n_frames=b - a)


def check_reel_output(folder: Path, inputs: list[tuple[str, Path]], *, overwrite: bool) -> None:
    """Refuse, before any work, a reel folder that would destroy something.

    A new reel goes into a new or empty folder whose name ends in ``.vdubreel``;
    an existing reel is replaced only with ``overwrite``; a folder holding anything
    else, or any input, never is.
    """
    out = Output(folder, "REEL")
    check_name_length(folder, "the reel")
    if folder.suffix != SUFFIX:
        raise OutputError(f"a reel is a folder named NAME{SUFFIX}, got {folder.name}")
    check_not_source(out, inputs=inputs)
    if folder.exists() and not folder.is_dir():
        raise OutputError(f"cannot make the reel {folder}: it is a file")
    if folder.is_dir() and any(folder.iterdir()):
        if not (folder / REEL_FILE).is_file():
            raise OutputError(f"cannot make the reel in {folder}: the folder holds other files; choose a new name")
        if not overwrite:
            raise OutputError(f"{folder} already holds a reel; pass --overwrite to replace it, or choose another name")
        extra = [p.name for p in folder.iterdir() if p.name not in REEL_ENTRIES]
        if extra:
            raise OutputError(f"cannot replace the reel {folder}: it also holds {extra[0]}, which is not the reel's; "
                              "move it out first")


def new_reel(folder: Path, *, picture: Path, stem: Path, takes: list[Path], timeline: Path | None = None,
             overwrite: bool = False, step=None, warn=None) -> Reel:
    """Make a reel folder: shots, placed takes, shot projects (see the module docstring).

    Parameters
    ----------
    folder : Path
        ``NAME.vdubreel``: new, empty, or (with ``overwrite``) a reel to replace.
    picture : Path
        The reel's picture.
    stem : Path
        The dub stem, conformed to the picture.
    takes : list of Path
        The dubber's takes (videos with the dubber's voice).
    timeline : Path, optional
        ``.otio`` or ``.edl``; without it the shots come from cut detection.
    overwrite : bool
    step : callable, optional
        ``step(label)`` -> context manager yielding a Progress (the command line's bars).
    warn : callable, optional
        ``warn(sentence)``.

    Returns
    -------
    Reel
        Saved.

    Raises
    ------
    VdubError
        One sentence, before any work where the inputs or the folder are unusable.
    """
    from vdub_studio.media import probe, read_audio
    from vdub_studio.media.timecode import source_timecode
    from vdub_studio.pipeline.timing import stem_start

    warn = warn or (lambda _m: None)
    folder, picture, stem = Path(folder), Path(picture), Path(stem)
    takes = [Path(t) for t in takes]
    inputs = [("picture", picture), ("dub stem", stem)] + [("take", t) for t in takes] + (
        [("timeline", timeline)] if timeline is not None else [])
    for role, p in inputs:
        if not Path(p).is_file():
            raise MediaError(f"the {role} {p} is not a file")
    for t in takes:
        if same_path(t, picture) or same_path(t, stem):
            raise VdubError(f"the take {t.name} is the picture or the stem; give the dubber's own recordings")
    check_reel_output(folder, inputs, overwrite=overwrite)
    info = probe(picture)
    info.check_complete()
    for t in takes:
        probe(t).check_complete()
    fps, frames = Fraction(info.fps), info.timeline_frames
    start_tc = source_timecode(picture) or "00:00:00:00"
    stem_samples, rate = read_audio(stem, rate=None, mono=True)
    if stem_samples.size == 0:
        raise MediaError(f"the dub stem {stem} is empty")
    s0, _ = stem_start(picture, stem)
    if timeline is not None:
        parts = read_timeline(Path(timeline), fps=fps, frames=frames, start_timecode=start_tc)
    else:
        with _step(step, "finding the cuts") as p:
            parts = shots_from_cuts(picture, frames, progress=p)

    created = CreatedPaths()
    parent = folder.resolve().parent
    work = parent / f".{folder.name}.{os.getpid()}.part"
    try:
        created.mkdir(parent)
        if work.exists():
            shutil.rmtree(work)
        work.mkdir()
        created.add_tree(work)
        reel = _build(work, picture=picture, stem=stem, takes=takes, timeline=timeline, parts=parts, fps=fps,
                      frames=frames, start_tc=start_tc, stem_samples=stem_samples, rate=rate, stem_start_s=s0,
                      step=step, warn=warn)
        _publish(work, folder)
        created.forget()
    except BaseException:
        created.remove()
        raise
    return Reel.load(folder)


def _publish(work: Path, folder: Path) -> None:
    """Rename the finished reel onto ``folder``; an old reel there goes only once the new one is in place."""
    old = None
    if folder.is_dir():
        if any(folder.iterdir()):
            old = folder.parent / f".{folder.name}.{os.getpid()}.old"
            os.replace(folder, old)
        else:
            folder.rmdir()
    try:
        os.replace(work, folder)
    except BaseException:
        if old is not None:   # the old reel goes back where it was
            os.replace(old, folder)
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def _build(work: Path, *, picture: Path, stem: Path, takes: list[Path], timeline: Path | None,
           parts: list[TimelineShot], fps: Fraction, frames: int, start_tc: str, stem_samples: np.ndarray,
           rate: int, stem_start_s: float, step, warn) -> Reel:
    from vdub_studio.media import probe
    from vdub_studio.media.lossless import copy_range_lossless

    placed = place_takes(takes, stem_samples, rate, work)
    durations = {t.name: probe(path).duration for t, path in zip(placed, takes)}
    spans = take_spans(placed, stem_start_s=stem_start_s, durations=durations)
    chosen = assign_takes(parts, spans, fps)
    hop = 0.01
    active = _stem_activity(stem_samples, rate, hop)
    dialogue = _dialogue(picture)
    reel = Reel(folder=work, picture=MediaRef.of(picture, work), stem=MediaRef.of(stem, work), fps=fps,
                frames=frames, start_timecode=start_tc, stem_start_s=float(stem_start_s),
                timeline=MediaRef.of(timeline, work) if timeline is not None else None, takes=placed)
    (work / "media").mkdir()
    (work / "shots").mkdir()
    width = max(2, len(str(len(parts))))
    for i, (part, take) in enumerate(zip(parts, chosen)):
        name = f"shot_{i + 1:0{width}d}"
        record_in = reel.timecode_of(part.start)
        shot = Shot(name, part.start, part.stop, record_in=record_in, source_in=part.source_in or record_in,
                    source_name=part.source_name, take=take)
        with _step(step, f"{name} (frames {part.start}-{part.stop - 1})") as p:
            clip = reel.shot_clip(name)
            copy_range_lossless(picture, clip, part.start, part.stop, progress=p.sub(0.0, 0.3, "copying the shot"))
            speech = dub_speech_s(stem_samples, rate, active, hop, part.start / float(fps) - stem_start_s,
                                  part.stop / float(fps) - stem_start_s)
            if speech < MIN_SPEECH_S:
                shot = replace(shot, status=ShotStatus.SKIPPED,
                               skip_reason=f"no dub speech in its range ({speech:.2f} s of speech in the stem)")
            else:
                shot = _choose_face(shot, clip, dialogue, fps, p.sub(0.3, 1.0, "looking for the faces"))
        _shot_project(reel, shot)
        reel.shots.append(shot)
    used = {s.take for s in reel.shots}
    for i, t in enumerate(reel.takes):
        if t.placed and t.name not in used:
            at = reel.stem_start_s + t.start_s()
            reel.takes[i] = replace(t, note=f"placed at {at:.3f} s on the picture, where another take covers "
                                            "more of each shot (or no shot is)")
        if reel.takes[i].name not in used:
            warn(f"take {t.name} matches no shot: {reel.takes[i].note}")
    reel.save()
    return reel


def _choose_face(shot: Shot, clip: Path, dialogue, fps: Fraction, progress: Progress) -> Shot:
    """The shot with its speaking face chosen, or skipped when it shows none."""
    from vdub_studio.capture.speaker import speaking_face, survey_faces
    from vdub_studio.media import iter_frames, probe

    info = probe(clip)
    w, h = info.display_size
    survey = survey_faces(iter_frames(clip), fps=float(fps), width=w, height=h, n_frames=shot.frames,
                          progress=progress)
    if survey.faces_seen == 0:
        return replace(shot, status=ShotStatus.SKIPPED, skip_reason="no face in the shot")
    choice = speaking_face(survey, _dialogue_loudness(dialogue, shot.start, shot.stop, fps))
    face = None if choice.face is None else [int(choice.face[0]), float(choice.face[1]), float(choice.face[2])]
    return replace(shot, face=face, face_auto=True, face_score=None if choice.score is None else round(choice.score, 4),
                   faces_seen=choice.faces_seen)


def shot_placement(reel: Reel, shot: Shot) -> dict:
    """The ``shot`` record of a shot project (``core/document.py:ShotPlacement``): the stem and the take on the
    shot's own timeline."""
    a = shot.start / float(reel.fps)
    out = {"clip": str(reel.picture_path()), "frames": [shot.start, shot.stop], "stem_start_s": reel.stem_start_s - a}
    if shot.take is not None:
        take = reel.take(shot.take)
        out["dubber_start_s"] = reel.stem_start_s + take.start_s() - a
        out["placement_confidence"] = take.confidence
    return out


def _shot_project(reel: Reel, shot: Shot) -> Project:
    """Create the shot's project (today's format) from its clip, its take and the stem."""
    dubber = reel.take_path(shot.take) if shot.take is not None else None
    proj = Project.create(reel.shot_project(shot), reel.shot_clip(shot), dubber, dub_audio=reel.stem_path())
    proj.update(shot=shot_placement(reel, shot), reel_shot=shot.name, target_face=shot.face)
    proj.save()
    return proj


def set_face(reel: Reel, name: str, face) -> Shot:
    """Choose the dubbed face of shot ``name`` by hand (``"auto"``: back to the automatic choice).

    The shot project follows the new face (its capture is redone at the next
    analysis) and an analysed shot goes back to pending.

    Parameters
    ----------
    reel : Reel
    name : str
    face : int, (x, y), (frame, x, y) or "auto"
    """
    shot = reel.shot(name)
    proj = Project.load(reel.shot_project(shot), check_media=False)
    if face == "auto":
        auto = _choose_face(shot, reel.shot_clip(shot), _dialogue(reel.picture_path()), reel.fps, null_progress())
        if auto.status is ShotStatus.SKIPPED:
            raise VdubError(f"shot {name}: {auto.skip_reason}")
        new_face, changes = auto.face, {"face": auto.face, "face_auto": True, "face_score": auto.face_score,
                                        "faces_seen": auto.faces_seen}
    else:
        new_face = list(face) if isinstance(face, tuple) else face
        changes = {"face": new_face, "face_auto": False, "face_score": None}
    if new_face != shot.face and shot.status in (ShotStatus.ANALYSED, ShotStatus.NEEDS_REVIEW, ShotStatus.APPROVED):
        changes["status"] = ShotStatus.PENDING
    proj.target_face = new_face
    proj.save()
    return reel.commit_shot(name, **changes)


def reel_summary(reel: Reel) -> dict:
    """What a reel holds, for ``reel info``: the takes with their placement and every shot."""
    takes = []
    used = {s.take for s in reel.shots}
    for t in reel.takes:
        row = {"name": t.name, "file": str(reel.take_path(t)), "placed": t.placed}
        if t.placed:
            row.update(offset_samples=t.offset_samples, rate=t.rate, start_s=round(reel.stem_start_s + t.start_s(), 6),
                       confidence=t.confidence)
        if t.name not in used:
            row["matches_no_shot"] = t.note or "covers no shot"
        takes.append(row)
    shots = []
    for s in reel.shots:
        row = {"name": s.name, "frames": [s.start, s.stop], "record_in": s.record_in, "source_in": s.source_in,
               "status": s.status.value, "take": s.take or "none (the stem alone drives the mouth)",
               "face": "largest" if s.face is None else s.face,
               "face_chosen": "automatically" if s.face_auto else "by the editor", "faces_seen": s.faces_seen}
        if s.source_name:
            row["source_name"] = s.source_name
        if s.face_score is not None:
            row["face_score"] = s.face_score
        for key in ("skip_reason", "notes", "error"):
            if getattr(s, key):
                row[key] = getattr(s, key)
        shots.append(row)
    counts: dict[str, int] = {}
    for s in reel.shots:
        counts[s.status.value] = counts.get(s.status.value, 0) + 1
    return {"reel": str(reel.folder), "picture": str(reel.picture_path()), "stem": str(reel.stem_path()),
            "fps": float(reel.fps), "frames": reel.frames, "start_timecode": reel.start_timecode,
            "stem_start_s": reel.stem_start_s, "shots_by_status": counts, "takes": takes, "shots": shots}


def load_reel(folder: Path) -> Reel:
    """Open a reel for a command, its media checked (a moved or changed file is one sentence)."""
    return Reel.load(folder, check_media=True)

