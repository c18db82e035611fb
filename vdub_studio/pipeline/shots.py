"""Shots inside a clip: a dub is computed for one continuous shot (docs/architecture.md, "Cuts").

The face track, the face models, the appearance and the retrieval's temporal
term all assume that the picture does not jump. ``dub`` therefore looks for
hard cuts (:func:`~vdub_studio.pipeline.cuts.check_cuts`) in both clips before
any work, and refuses a clip that has one unless asked to dub the target's
parts as separate shots (:func:`dub_parts`), each through the stage graph
(:mod:`vdub_studio.pipeline.graph`).
"""

from __future__ import annotations

import json
import os
from dataclasses import replace
from fractions import Fraction
from pathlib import Path

from vdub_studio.core.atomic import atomic_write_text
from vdub_studio.core.errors import MediaError, NoFaceError, VdubError
from vdub_studio.core.project import SUFFIX, file_sha256
from vdub_studio.core.safety import CreatedPaths
from vdub_studio.media import AudioSource, VideoWriter, iter_frames, probe
from vdub_studio.media.cuts import Cut
from vdub_studio.media.lossless import copy_range_lossless
from vdub_studio.pipeline import graph, stages
from vdub_studio.pipeline.cuts import CUT_POLICIES, CUTS_VERSION, check_cuts, project_cuts
from vdub_studio.pipeline.projects import DubResult, open_or_create
from vdub_studio.pipeline.provenance import altered_regions, publish_provenance, shift_changes
from vdub_studio.pipeline.streams import prefetch
from vdub_studio.pipeline.timing import match_take, stem_start

#: :mod:`vdub_studio.pipeline.cuts` holds the cut checks; they are named here too, where they were first
__all__ = ["CUT_POLICIES", "CUTS_VERSION", "SHOTS_FILE", "check_cuts", "dub_parts", "parts_of", "project_cuts"]

SHOTS_FILE = "shots.json"
SHOTS_SCHEMA = 1


def parts_of(cuts: list[Cut] | list[int], n_frames: int) -> list[tuple[int, int]]:
    """The shots ``[start, stop)`` a clip of ``n_frames`` falls into at ``cuts`` (Cut objects or first frames).

    Examples
    --------
    >>> parts_of([75], 150)
    [(0, 75), (75, 150)]
    """
    edges = [0] + sorted(int(getattr(c, "frame", c)) for c in cuts) + [int(n_frames)]
    return [(a, b) for a, b in zip(edges[:-1], edges[1:]) if b > a]


def _shot_folder(folder: Path, target_sha: str) -> None:
    """Raise :class:`MediaError` unless ``folder`` may hold this clip's shots (new, empty, or its own)."""
    if not folder.exists():
        return
    if (folder / "project.json").is_file():
        raise MediaError(f"{folder} is a project of one shot; choose another --project folder for the shots")
    record = folder / SHOTS_FILE
    if record.is_file():
        try:
            same = json.loads(record.read_text()).get("target_sha256") == target_sha
        except (OSError, ValueError):
            same = False
        if not same:
            raise MediaError(f"{folder} holds the shots of another clip; choose another --project folder")
        return
    if not folder.is_dir() or any(folder.iterdir()):
        raise MediaError(f"{folder} exists and is not a shot folder; choose another --project folder")


def dub_parts(target: Path, dubber: Path | None, cuts: list[Cut], *, output: Path, script: str | None, dub_audio: Path | None,
              folder: Path, fmt: str, faces: dict | None, english: bool, offset, step, provenance: bool = True):
    """Dub the parts of a target with cuts as separate shots and write them as one output.

    Each part is copied losslessly (:func:`~vdub_studio.media.lossless.copy_range_lossless`)
    into ``folder/media/`` and gets a shot project ``folder/shot_NN.vdub`` in
    today's format, placed on the whole clip's timeline: the stem's start and the
    dubber take's place (found once in the whole stem) are moved by the part's
    start. The output holds every part in order with the whole dub (the stem
    untouched, or the dubber clip's audio from the clip's first frame). A part
    without a face is left as it is and marked skipped in ``folder/shots.json``.
    With ``provenance`` the output is signed (``docs/provenance.md``): the
    re-synthesised frames of every dubbed shot, on the output's frame numbers.

    Returns
    -------
    DubResult
        Its ``project`` is the first dubbed shot's, ``shots`` the record of every shot.
    """
    if offset == "auto":
        raise VdubError("--offset auto lines up one shot; with --cuts split give --offset SECONDS")
    info = probe(target)
    fps = Fraction(info.fps)
    parts = parts_of(cuts, info.timeline_frames)
    conf = None
    if dub_audio is not None:
        s0, _ = stem_start(target, dub_audio)
        if offset is not None:
            take0 = float(offset)
        elif probe(dubber).has_audio:
            m = match_take(dubber, dub_audio)
            take0, conf = s0 + m.seconds, float(m.confidence)
        else:
            take0 = 0.0
        audio = AudioSource.from_file(dub_audio, skip_s=-s0)
    else:
        s0, take0 = None, float(offset or 0.0)
        audio = AudioSource.from_file(dubber, skip_s=-take0)
    target_sha = file_sha256(target)
    _shot_folder(folder, target_sha)
    shots: list[dict] = []
    first = None
    width, height = info.display_size
    created = CreatedPaths()
    changes: list[dict] = []
    # a folder that exists (empty, or these shots from an earlier run) keeps what it had
    before = os.listdir(folder) if folder.is_dir() else None
    try:
        created.mkdir(folder)
        created.mkdir(Path(output).parent)
        (folder / "media").mkdir(exist_ok=True)
        existed = Path(output).exists()
        with VideoWriter(output, fps=fps, width=width, height=height, format=fmt, audio=audio) as writer:
            dubber_track = None
            for i, (a, b) in enumerate(parts):
                name = f"shot_{i + 1:02d}"
                with step(f"shot {i + 1} of {len(parts)} (frames {a}-{b - 1})") as p:
                    clip = folder / "media" / f"{name}.mkv"
                    if not clip.is_file():
                        copy_range_lossless(target, clip, a, b, progress=p.sub(0.0, 0.05, "copying the shot"))
                    proj, _ = open_or_create(folder / f"{name}{SUFFIX}", clip, dubber, dub_audio=dub_audio,
                                             script=script)
                    shot = {"clip": str(Path(target).resolve()), "frames": [a, b],
                            "dubber_start_s": take0 - float(a / fps)}
                    if s0 is not None:
                        shot["stem_start_s"] = s0 - float(a / fps)
                    if conf is not None:
                        shot["placement_confidence"] = conf
                    proj.update(shot=shot, params=replace(proj.params, english_dub=english),
                                **{key: choice for key, choice in (faces or {}).items() if choice is not None})
                    proj.save()
                    entry = {"name": name, "frames": [a, b], "project": f"{name}{SUFFIX}", "status": "dubbed"}
                    renderer = None
                    try:
                        state = graph.run(proj, until="capture_target", progress=p.sub(0.05, 0.3, "tracking the actor"))
                    except NoFaceError as exc:
                        entry.update(status="skipped", reason=str(exc))
                    else:
                        path = stages.track_path(proj, "dubber")
                        if dubber_track is None:
                            state = graph.run(proj, until="capture_dubber", state=state,
                                              progress=p.sub(0.3, 0.5, "tracking the dubber"))
                            dubber_track = state.dubber_track
                        else:
                            if not path.is_file():
                                dubber_track.save(path, tag=stages.track_tag(proj, "dubber"))  # the same take: tracked once
                            state = graph.of_tracks(proj, state.target_track, dubber_track)
                        state, _summary = graph.analyse_shot(proj, state=state,
                                                   progress=p.sub(0.5, 0.75, "synthesising the motion"))
                        renderer = graph.shot_renderer(proj, state, progress=p.sub(0.75, 0.85,
                                                                                   "estimating the appearance"))
                        first = first or proj
                        if provenance:
                            changes += shift_changes(altered_regions(proj, 0, b - a), a)
                    try:
                        out = p.sub(0.85, 1.0, "rendering")
                        for t, rgb in prefetch(iter_frames(clip)):
                            writer.write(rgb if renderer is None else renderer.render(t, rgb).frame)
                            out.update(t + 1, b - a)
                    finally:
                        if renderer is not None:
                            renderer.close()
                    shots.append(entry)
            if first is None:   # raised inside the writer: no output is left
                raise NoFaceError(f"no shot of {Path(target).name} shows a face")
        if not existed:
            created.add(output)
        if provenance:
            publish_provenance(first, Path(output), fmt, frames=(0, info.timeline_frames), changes=changes)
        atomic_write_text(folder / SHOTS_FILE, json.dumps(
            {"schema_version": SHOTS_SCHEMA, "target": str(Path(target).resolve()), "target_sha256": target_sha,
             "cuts": [a for a, _ in parts[1:]], "shots": shots}, indent=2))
    except BaseException:
        created.add_new_entries(folder, before or ())  # media/, the shot projects, shots.json of this run
        created.remove()
        raise
    return DubResult(first, Path(output), info.timeline_frames, tuple(shots))
