"""Shots inside a clip: a dub is computed for one continuous shot (docs/architecture.md, "Cuts").

The face track, the face models, the appearance and the retrieval's temporal
term all assume that the picture does not jump. ``dub`` therefore looks for
hard cuts (:func:`~vdub_studio.media.cuts.detect_cuts`) in both clips before
any work, and refuses a clip that has one unless asked to dub the target's
parts as separate shots (:func:`dub_parts`).
"""

from __future__ import annotations

from pathlib import Path

from vdub_studio.core.errors import MediaError
from vdub_studio.core.project import Project
from vdub_studio.pipeline.cache import StageCache, stage_key

CUTS_VERSION = 1
CUT_POLICIES = ("refuse", "split")


def _where(cuts) -> str:
    first = ", ".join(f"frame {c.frame} ({c.seconds:.2f} s)" for c in cuts[:3])
    return first + (f" and {len(cuts) - 3} more" if len(cuts) > 3 else "")


def check_cuts(target: Path, dubber: Path, *, policy: str = "refuse", progress=None) -> list:
    """The target's cuts; raise :class:`MediaError` for a cut the policy does not allow.

    A cut in the dubber's take is always refused (its motion would jump); a cut
    in the target is refused unless ``policy`` is ``"split"``.
    """
    from vdub_studio.media.cuts import detect_cuts

    if policy not in CUT_POLICIES:
        raise ValueError(f"policy must be one of {CUT_POLICIES}, got {policy!r}")
    take = detect_cuts(dubber) if dubber is not None else None   # None: an audio-driven dub
    if take:
        raise MediaError(f"the dubber take {Path(dubber).name} has a hard cut at {_where(take)}: "
                         "give one continuous take")
    cuts = detect_cuts(target, progress=progress)
    if cuts and policy == "refuse":
        raise MediaError(f"the target {Path(target).name} has a hard cut at {_where(cuts)}: dub each shot on its own, "
                         "or pass --cuts split to dub the parts as separate shots")
    return cuts


def project_cuts(project: Project, role: str, *, store: bool = True) -> list[int]:
    """First frames of the shots after each cut in the project's ``role`` clip (cached by content).

    ``store=False`` reads the cache but never writes it (``info`` only reads).
    """
    import numpy as np

    from vdub_studio.media.cuts import detect_cuts

    ref = project.target if role == "target" else project.dubber
    cache = StageCache(project.cache_dir)
    key = stage_key("detect_cuts", CUTS_VERSION, inputs=[ref.sha256])
    hit = cache.get(key)
    if hit is not None:
        return [int(f) for f in hit["frames"]]
    path = project.target_path() if role == "target" else project.dubber_path()
    frames = [c.frame for c in detect_cuts(path)]
    if store:
        cache.put(key, {"frames": np.asarray(frames, dtype=np.int64)})
    return frames


SHOTS_FILE = "shots.json"
SHOTS_SCHEMA = 1


def parts_of(cuts, n_frames: int) -> list[tuple[int, int]]:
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
    import json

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


def dub_parts(target: Path, dubber: Path, cuts, *, output: Path, script: str | None, dub_audio: Path | None,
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
    import json
    import os
    from dataclasses import replace
    from fractions import Fraction

    from vdub_studio.core.atomic import atomic_write_text
    from vdub_studio.core.errors import NoFaceError, VdubError
    from vdub_studio.core.project import SUFFIX, file_sha256
    from vdub_studio.core.safety import CreatedPaths
    from vdub_studio.media import AudioSource, VideoWriter, iter_frames, probe
    from vdub_studio.media.lossless import copy_range_lossless
    from vdub_studio.pipeline import stages
    from vdub_studio.pipeline.dub import DubResult, build_renderer, open_or_create, synthesise_motion_stage
    from vdub_studio.pipeline.streams import prefetch
    from vdub_studio.pipeline.timing import match_take, stem_start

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
                    proj.extra["shot"] = shot
                    for key, choice in (faces or {}).items():
                        if choice is not None:
                            proj.extra[key] = list(choice) if isinstance(choice, tuple) else choice
                    proj.params = replace(proj.params, english_dub=english)
                    proj.save()
                    entry = {"name": name, "frames": [a, b], "project": f"{name}{SUFFIX}", "status": "dubbed"}
                    renderer = None
                    try:
                        target_track = stages.capture(proj, "target", progress=p.sub(0.05, 0.3, "tracking the actor"))
                    except NoFaceError as exc:
                        entry.update(status="skipped", reason=str(exc))
                    else:
                        path = stages.track_path(proj, "dubber")
                        if dubber_track is None:
                            dubber_track = stages.capture(proj, "dubber", progress=p.sub(0.3, 0.5, "tracking the dubber"))
                        elif not path.is_file():
                            dubber_track.save(path)      # the same take: tracked once
                        motion = synthesise_motion_stage(proj, target_track, dubber_track,
                                                         progress=p.sub(0.5, 0.75, "synthesising the motion"))
                        renderer = build_renderer(proj, target=target_track, motion=motion,
                                                  progress=p.sub(0.75, 0.85, "estimating the appearance"))
                        first = first or proj
                        if provenance:
                            from vdub_studio.pipeline.provenance import altered_regions, shift_changes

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
            from vdub_studio.pipeline.provenance import publish_provenance

            publish_provenance(first, Path(output), fmt, frames=(0, info.timeline_frames), changes=changes)
        atomic_write_text(folder / SHOTS_FILE, json.dumps(
            {"schema_version": SHOTS_SCHEMA, "target": str(Path(target).resolve()), "target_sha256": target_sha,
             "cuts": [a for a, _ in parts[1:]], "shots": shots}, indent=2))
    except BaseException:
        created.add_new_entries(folder, before or ())  # media/, the shot projects, shots.json of this run
        created.remove()
        raise
    return DubResult(first, Path(output), info.timeline_frames, tuple(shots))
