"""The reel as a timeline for the online editor: OpenTimelineIO, and a CMX 3600 EDL through its adapter.

``docs/reels.md`` ("Delivery") says how an NLE conforms it. :func:`reel_timeline`
builds an :class:`opentimelineio.schema.Timeline` whose start is the picture's
source timecode:

- track ``V1`` holds the picture, one clip over the whole reel;
- track ``V2`` holds each dubbed shot as a clip at its record frames (gaps
  between them), so laid over V1 it replaces exactly those frames;
- track ``A1`` holds the dub stem, from where it sits on the picture's timeline,
  counted in the stem's samples (a stem placed by timecode can start between frames).

Each clip's ``metadata["vdub_studio"]`` carries the shot's name, status and
record frames. A CMX 3600 EDL holds one video track, so :func:`write_edl`
writes the reel as delivered: one event per run of the picture and per dubbed
shot, in record order, with the picture's record timecode.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from fractions import Fraction
from pathlib import Path

from vdub_studio.core.errors import VdubError
from vdub_studio.core.safety import Output, check_outputs
from vdub_studio.pipeline.reel_delivery import ShotCut, check_shots, delivery_runs, picture_start_frame

#: Suffixes of the two timeline formats.
OTIO_SUFFIXES = (".otio",)
EDL_SUFFIXES = (".edl",)


def _rate(fps: Fraction) -> float:
    return float(Fraction(fps).limit_denominator(100000))


def _reel_name(text: str) -> str:
    """An EDL reel name: letters and digits, at most 8 (the CMX 3600 field)."""
    import re

    name = re.sub(r"[^A-Za-z0-9]+", "", text).upper()[:8]
    return name or "AX"


def _media(path: Path, start: int, frames: int, rate: float):
    """A clip's media: the file, or for a PNG sequence folder an image sequence of ``frame_NNNNNN.png``."""
    import opentimelineio as otio

    if Path(path).is_dir():
        ref = otio.schema.ImageSequenceReference(
            target_url_base=Path(path).resolve().as_uri() + "/", name_prefix="frame_", name_suffix=".png",
            start_frame=0, frame_step=1, rate=rate, frame_zero_padding=6)
    else:
        ref = otio.schema.ExternalReference(target_url=Path(path).resolve().as_uri())
    ref.available_range = otio.opentime.TimeRange(otio.opentime.RationalTime(start, rate),
                                                  otio.opentime.RationalTime(frames, rate))
    ref.name = Path(path).name
    return ref


def _shot_meta(shot: ShotCut) -> dict:
    return {"shot": shot.name, "status": shot.status, "record_frames": [shot.start, shot.stop],
            "flags": list(shot.flags)}


def reel_timeline(picture: str | os.PathLike, shots: Sequence[ShotCut], stem: str | os.PathLike | None = None,
                  *, name: str | None = None):
    """The reel as an OpenTimelineIO timeline (see the module's text).

    Parameters
    ----------
    picture : path-like
        The reel's picture.
    shots : sequence of ShotCut
        The shots; those with ``media`` go on V2.
    stem : path-like, optional
        The dub stem (A1).
    name : str, optional
        The timeline's name (default: the picture's file name without suffix).

    Returns
    -------
    opentimelineio.schema.Timeline

    Raises
    ------
    VdubError
        If the shots overlap or leave the picture, or a file cannot be read.
    """
    import opentimelineio as otio

    from vdub_studio.media import probe

    picture = Path(picture)
    info = probe(picture)
    fps, n = Fraction(info.fps), info.timeline_frames
    rate = _rate(fps)
    ordered = check_shots(shots, n)
    tc0 = picture_start_frame(picture, fps)
    rt = otio.opentime.RationalTime
    tl = otio.schema.Timeline(name=name or picture.stem, global_start_time=rt(tc0, rate))
    tl.metadata["vdub_studio"] = {"picture": str(picture.resolve()), "frames": n, "fps": str(fps)}

    v1 = otio.schema.Track(name="V1", kind=otio.schema.TrackKind.Video)
    pic = otio.schema.Clip(name=picture.stem, media_reference=_media(picture, tc0, n, rate),
                           source_range=otio.opentime.TimeRange(rt(tc0, rate), rt(n, rate)))
    pic.metadata["cmx_3600"] = {"reel": _reel_name(picture.stem)}
    pic.metadata["vdub_studio"] = {"role": "picture"}
    v1.append(pic)

    v2 = otio.schema.Track(name="V2", kind=otio.schema.TrackKind.Video)
    at = 0
    for s in ordered:
        if not s.dubbed:
            continue
        if s.start > at:
            v2.append(otio.schema.Gap(source_range=otio.opentime.TimeRange(rt(0, rate), rt(s.start - at, rate))))
        src0 = picture_start_frame(Path(s.media), fps)
        clip = otio.schema.Clip(name=s.name, media_reference=_media(Path(s.media), src0, s.frames, rate),
                                source_range=otio.opentime.TimeRange(rt(src0, rate), rt(s.frames, rate)))
        clip.metadata["cmx_3600"] = {"reel": _reel_name(s.name)}
        clip.metadata["vdub_studio"] = {"role": "dubbed shot", **_shot_meta(s)}
        v2.append(clip)
        at = s.stop
    tl.tracks.append(v1)
    tl.tracks.append(v2)

    if stem is not None:
        tl.tracks.append(_stem_track(picture, Path(stem)))
    return tl


def _stem_track(picture: Path, stem: Path):
    """Track A1: the stem where it sits on the picture's timeline, counted in the stem's own samples.

    A stem that starts before the picture (by timecode) is shown from the
    picture's first frame: its earlier samples are before the reel.
    """
    import opentimelineio as otio

    from vdub_studio.media.audio import read_audio
    from vdub_studio.pipeline.timing import stem_start

    samples, srate = read_audio(stem, rate=None, mono=True)
    offset, _ = stem_start(picture, stem)
    rt = otio.opentime.RationalTime
    lead = round(offset * srate)
    skip = max(-lead, 0)
    a1 = otio.schema.Track(name="A1", kind=otio.schema.TrackKind.Audio)
    if lead > 0:
        a1.append(otio.schema.Gap(source_range=otio.opentime.TimeRange(rt(0, srate), rt(lead, srate))))
    ref = otio.schema.ExternalReference(target_url=stem.resolve().as_uri(),
                                        available_range=otio.opentime.TimeRange(rt(0, srate), rt(len(samples), srate)))
    ref.name = stem.name
    clip = otio.schema.Clip(name=stem.stem, media_reference=ref,
                            source_range=otio.opentime.TimeRange(rt(skip, srate),
                                                                 rt(max(len(samples) - skip, 1), srate)))
    clip.metadata["vdub_studio"] = {"role": "dub stem", "sample_rate": srate, "samples": len(samples),
                                    "start_s": offset}
    a1.append(clip)
    return a1


def record_ranges(timeline, track: int = 1) -> list[tuple[str, int, int]]:
    """``(clip name, first record frame, end frame)`` of each clip of a video track, on the record timecode.

    The record frame counts from timecode 00:00:00:00 (the timeline's
    ``global_start_time`` plus the clip's place in its track), so an OTIO
    file and an EDL of the same reel compare directly.
    """
    import opentimelineio as otio

    tracks = [t for t in timeline.tracks if t.kind == otio.schema.TrackKind.Video]
    tr = tracks[track]
    g = timeline.global_start_time
    base = 0 if g is None else int(round(g.value))
    out = []
    for clip in tr.find_clips():
        r = clip.transformed_time_range(clip.trimmed_range(), timeline.tracks)
        start = int(round(r.start_time.value)) + base
        out.append((clip.name, start, start + int(round(r.duration.value))))
    return out


def edl_timeline(picture: str | os.PathLike, shots: Sequence[ShotCut], *, name: str | None = None):
    """The reel as delivered on one video track (picture runs and dubbed shots), for a CMX 3600 EDL.

    The track's ``source_range`` starts at minus the record timecode, the way
    the EDL adapter itself reads an EDL, so the events carry the picture's
    record timecode.
    """
    import opentimelineio as otio

    from vdub_studio.media import probe

    picture = Path(picture)
    info = probe(picture)
    fps, n = Fraction(info.fps), info.timeline_frames
    rate = _rate(fps)
    ordered = check_shots(shots, n)
    by_name = {s.name: s for s in ordered}
    tc0 = picture_start_frame(picture, fps)
    rt = otio.opentime.RationalTime
    tl = otio.schema.Timeline(name=name or picture.stem)
    v = otio.schema.Track(name="V", kind=otio.schema.TrackKind.Video)
    v.source_range = otio.opentime.TimeRange(rt(-tc0, rate), rt(n, rate))
    for run in delivery_runs(picture, ordered, n):
        if run.source == picture:
            clip = otio.schema.Clip(name=picture.stem, media_reference=_media(picture, tc0, n, rate),
                                    source_range=otio.opentime.TimeRange(rt(tc0 + run.start, rate),
                                                                         rt(run.frames, rate)))
            clip.metadata["cmx_3600"] = {"reel": _reel_name(picture.stem)}
        else:
            shot = by_name[run.label]
            src0 = picture_start_frame(Path(shot.media), fps)
            clip = otio.schema.Clip(name=shot.name, media_reference=_media(Path(shot.media), src0, shot.frames, rate),
                                    source_range=otio.opentime.TimeRange(rt(src0, rate), rt(run.frames, rate)))
            clip.metadata["cmx_3600"] = {"reel": _reel_name(shot.name)}
        v.append(clip)
    tl.tracks.append(v)
    return tl


def write_otio(picture: str | os.PathLike, shots: Sequence[ShotCut], stem: str | os.PathLike | None,
               out: str | os.PathLike, *, overwrite: bool = False) -> Path:
    """Write the reel's timeline (:func:`reel_timeline`) as ``.otio`` (or a CMX 3600 ``.edl``, by suffix).

    Parameters
    ----------
    picture, shots, stem
        As for :func:`reel_timeline`.
    out : path-like
        ``NAME.otio``, or ``NAME.edl`` for the one-track EDL (:func:`edl_timeline`).
    overwrite : bool
        Whether an existing ``out`` may be replaced.

    Returns
    -------
    Path

    Raises
    ------
    VdubError
        For an output that is an input, exists (without ``overwrite``) or has another suffix.
    """
    out = Path(out)
    inputs = [("picture", Path(picture)), ("dub stem", None if stem is None else Path(stem))]
    inputs += [(f"render of shot {s.name}", s.media) for s in shots if s.media is not None]
    check_outputs([Output(out, "--otio", suffixes=OTIO_SUFFIXES + EDL_SUFFIXES)], inputs=inputs,
                  projects=[s.project for s in shots if s.project is not None], overwrite=overwrite)
    if out.suffix.lower() in EDL_SUFFIXES:
        return write_edl(picture, shots, out, overwrite=overwrite)
    text = _otio_text(reel_timeline(picture, shots, stem), "otio_json")
    _publish(out, text, overwrite)
    return out


def write_edl(picture: str | os.PathLike, shots: Sequence[ShotCut], out: str | os.PathLike, *,
              overwrite: bool = False) -> Path:
    """Write the reel as delivered (:func:`edl_timeline`) as a CMX 3600 EDL through OpenTimelineIO's adapter."""
    from vdub_studio.media import probe

    out = Path(out)
    inputs = [("picture", Path(picture))] + [(f"render of shot {s.name}", s.media) for s in shots if s.media]
    check_outputs([Output(out, "--edl", suffixes=EDL_SUFFIXES)], inputs=inputs,
                  projects=[s.project for s in shots if s.project is not None], overwrite=overwrite)
    rate = _rate(Fraction(probe(picture).fps))
    text = _otio_text(edl_timeline(picture, shots), "cmx_3600", rate=rate)
    _publish(out, text, overwrite)
    return out


def _otio_text(timeline, adapter: str, **kwargs) -> str:
    import opentimelineio as otio

    try:
        return otio.adapters.write_to_string(timeline, adapter, **kwargs)
    except otio.exceptions.NoKnownAdapterForExtensionError:   # pragma: no cover - a broken install
        raise VdubError(f"OpenTimelineIO has no {adapter} adapter: install otio-cmx3600-adapter") from None
    except (otio.exceptions.AdapterDoesntSupportFunctionError, otio.exceptions.NotSupportedError) as exc:
        raise VdubError(f"cannot write the timeline as {adapter}: {exc}") from None


def _publish(out: Path, text: str, overwrite: bool) -> None:
    from vdub_studio.core.atomic import atomic_path

    with atomic_path(out, replace=overwrite) as tmp:
        tmp.write_text(text, encoding="utf-8")
