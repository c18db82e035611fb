"""The whole pipeline, as the command line runs it: dub, render, info.

``dub`` checks every input before any work, creates (or reuses) a project,
runs the stages and renders the shot with the dubbed audio. On any error it
removes what it created, so a failed run leaves no partial output.
"""

from __future__ import annotations

import contextlib
import shutil
import tempfile
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from vdub_studio.core.errors import MediaError, VdubError
from vdub_studio.core.progress import Progress, null_progress
from vdub_studio.core.project import PROJECT_FILE, SUFFIX, Project
from vdub_studio.pipeline import stages
from vdub_studio.pipeline.streams import BackgroundSink, prefetch


@dataclass(frozen=True)
class DubResult:
    """What :func:`dub` produced."""

    project: Project
    output: Path
    frames: int


def _same_file(a: Path, b: Path) -> bool:
    """Whether ``a`` and ``b`` name the same file (resolved paths, or one inode)."""
    try:
        if a.resolve() == b.resolve():
            return True
    except OSError:
        pass
    try:
        return a.samefile(b)
    except OSError:  # one of them does not exist yet
        return False


def check_output_not_input(output: Path, inputs) -> None:
    """Raise :class:`MediaError` if ``output`` is one of the ``inputs``.

    ``inputs`` is ``(role, path)`` pairs or a :class:`Project` (its target,
    dubber and dub audio), so an export can never overwrite the media it reads.
    """
    if isinstance(inputs, Project):
        inputs = project_inputs(inputs)
    output = Path(output)
    for role, path in inputs:
        if path is not None and _same_file(output, Path(path)):
            raise MediaError(f"cannot write {output}: it is the {role} clip of this project; choose another output")


def project_inputs(project: Project) -> list[tuple[str, Path]]:
    """The media a project reads, as ``(role, path)`` pairs."""
    refs = [("target", project.target_path()), ("dubber", project.dubber_path())]
    if project.dub_audio is not None:
        refs.append(("dub audio", project.dub_audio_path()))
    return refs


def check_output_writable(output: Path, fmt: str, inputs=()) -> None:
    """Raise :class:`MediaError` unless ``output`` can be written (checked before any work).

    ``inputs`` (``(role, path)`` pairs or a :class:`Project`) are files the
    output must not be: writing over the media being read is refused.
    """
    output = Path(output)
    check_output_not_input(output, inputs)
    for anc in (output.parent, *output.parent.parents):
        if anc.exists():
            if not anc.is_dir():
                raise MediaError(f"cannot write {output}: {anc} is not a folder")
            try:  # os.access says yes to root everywhere; a real file tells the truth
                with tempfile.TemporaryFile(dir=anc):
                    pass
            except OSError as exc:
                raise MediaError(f"cannot write {output}: folder {anc} is not writable ({exc.strerror})") from None
            break
    if fmt == "png":
        if output.exists() and not output.is_dir():
            raise MediaError(f"cannot write a PNG sequence to {output}: it is a file, not a folder")
    elif output.is_dir():
        raise MediaError(f"cannot write {output}: it is a folder")


def check_inputs(target: Path, dubber: Path, dub_audio: Path | None) -> None:
    """Probe every input and raise a clear :class:`MediaError` for the first unusable one."""
    from vdub_studio.media import probe

    probe(target)
    dub_info = probe(dubber)
    if dub_audio is not None:
        from vdub_studio.media import read_audio

        samples, _ = read_audio(dub_audio, rate=16000)
        if samples.size == 0:
            raise MediaError(f"the dub audio {dub_audio} is empty")
    elif not dub_info.has_audio:
        raise MediaError(f"the dubber clip {dubber} has no audio track; give the dubbed audio with --dub-audio")


def open_or_create(project_dir: Path, target: Path, dubber: Path, *, dub_audio: Path | None,
                   script: str | None) -> tuple[Project, bool]:
    """Open ``project_dir`` if it holds a project for the same media, else create it.

    Returns the project and whether it was created now.
    """
    if (project_dir / PROJECT_FILE).is_file():
        proj = Project.load(project_dir)
        if proj.target_path() != Path(target).resolve() or proj.dubber_path() != Path(dubber).resolve():
            raise VdubError(f"{project_dir} is a project for other media; choose another --project folder")
        changed = False
        if script is not None and script != proj.script:
            proj.script, changed = script, True
        if dub_audio is not None and proj.dub_audio_path() != Path(dub_audio).resolve():
            proj.relink("dub_audio", dub_audio)
            changed = True
        if changed:
            proj.save()
        return proj, False
    return Project.create(project_dir, target, dubber, dub_audio=dub_audio, script=script), True


def analyse(project: Project, *, save: bool = True, apply_events: bool = True,
            progress: Progress | None = None) -> dict:
    """Run every analysis stage of the project (cached) and return their results by name.

    ``save`` and ``apply_events`` are those of :func:`synthesise_motion_stage`.
    """
    progress = progress or null_progress()
    target = stages.capture(project, "target", progress=progress.sub(0.0, 0.35, "tracking the actor"))
    dubber = stages.capture(project, "dubber", progress=progress.sub(0.35, 0.7, "tracking the dubber"))
    motion = synthesise_motion_stage(project, target, dubber, save=save, apply_events=apply_events,
                                     progress=progress.sub(0.7, 1.0, "motion"))
    return {"target_track": target, "dubber_track": dubber, "motion": motion}


def synthesise_motion_stage(project: Project, target, dubber, *, save: bool = True, apply_events: bool = True,
                            progress: Progress | None = None):
    """Run the motion stages and put a summary in the project.

    With ``apply_events`` the detected events (merged with the editor's) are
    stored in the project; with ``save`` the project is saved. The editor turns
    both off: it applies the detections as one undoable step and saves when the
    user says so, so the analysis never writes edits the user may still discard.
    """
    from vdub_studio.media import probe
    from vdub_studio.pipeline.motion import summary, synthesise_motion

    motion = synthesise_motion(project, target, dubber, target_info=probe(project.target_path()),
                               dubber_info=probe(project.dubber_path()), apply_events=apply_events,
                               progress=progress)
    project.extra["analysis"] = summary(motion)
    if save:
        project.save()
    return motion


def composite_frame(session, t: int) -> np.ndarray:
    """The result frame ``t`` of a session's shot (the target frame until it is analysed)."""
    rgb = np.array(session.source_frame("target", t), copy=True)
    renderer = session.renderer()
    return rgb if renderer is None else renderer.render(t, rgb).frame


def build_renderer(project: Project, *, target=None, dubber=None, motion=None,
                   progress: Progress | None = None):
    """A :class:`~vdub_studio.pipeline.appearance.ShotRenderer` for the project (stages cached).

    Missing pieces (tracks, motion) are computed; the motion is recomputed from
    the project's stored events without detecting new ones.
    """
    from vdub_studio.media import probe
    from vdub_studio.pipeline.appearance import ShotRenderer, appearance_stage
    from vdub_studio.pipeline.motion import synthesise_motion

    progress = progress or null_progress()
    target = target or stages.capture(project, "target", progress=progress.sub(0.0, 0.2, "tracking the actor"))
    if motion is None:
        dubber = dubber or stages.capture(project, "dubber", progress=progress.sub(0.2, 0.4, "tracking the dubber"))
        motion = synthesise_motion(project, target, dubber, target_info=probe(project.target_path()),
                                   dubber_info=probe(project.dubber_path()), detect=False,
                                   progress=progress.sub(0.4, 0.6, "motion"))
    app = appearance_stage(project, target, motion.target_model, track_key=stages.capture_key(project, "target"),
                           progress=progress.sub(0.6, 1.0, "appearance"))
    return ShotRenderer(project, target, motion, app)


def dubber_offset(project: Project) -> float:
    """Where the dubber clip (and the dubbed audio) starts on the target timeline, in seconds."""
    if project.params.dubber_offset_s is not None:
        return float(project.params.dubber_offset_s)
    return float(project.extra.get("analysis", {}).get("dubber_offset_s", 0.0))


def dub_audio_source(project: Project, start_s: float = 0.0):
    """The dubbed audio as it sounds in the output from ``start_s`` on the target timeline.

    The dub is delayed by the dubber offset (silence before it) or, for a
    negative offset, its beginning is cut, so that it stays in sync with the
    mouth motion taken from the dubber.
    """
    from vdub_studio.media import AudioSource, read_audio

    shift = dubber_offset(project) - start_s
    if abs(shift) < 1e-6:
        return AudioSource.from_file(project.dub_audio_path())
    samples, rate = read_audio(project.dub_audio_path(), rate=None, mono=False)
    k = int(round(abs(shift) * rate))
    if shift > 0:
        pad = np.zeros((k,) + samples.shape[1:], samples.dtype)
        samples = np.concatenate([pad, samples])
    else:
        samples = samples[k:]
    if len(samples) == 0:
        return None
    return AudioSource.from_samples(samples, rate)


def render_project(project: Project, output: Path, *, fmt: str = "mp4",
                   frame_range: tuple[int, int | None] | None = None,
                   renderer=None, passthrough: bool = False, review: bool = False,
                   progress: Progress | None = None) -> int:
    """Render the project's shot with the dubbed audio; return the number of frames written.

    Frames are streamed: decoded, rendered and encoded one at a time. The
    output is written under a temporary name and renamed when complete.

    Parameters
    ----------
    project : Project
    output : Path
    fmt : {"mp4", "prores", "png"}
    frame_range : (start, stop), optional
        Target frames to render (``stop`` exclusive, None: to the end).
    renderer : ShotRenderer, optional
        Built with :func:`build_renderer` when omitted.
    passthrough : bool
        Write the original frames (only the audio is replaced).
    review : bool
        Write a side-by-side review render instead: original | dubber | result,
        each labelled, the dubber scaled to the target's height.
    progress : Progress, optional
    """
    from vdub_studio.media import VideoWriter, iter_frames, probe

    progress = progress or null_progress()
    check_output_not_input(output, project)
    info = probe(project.target_path())
    start, stop = frame_range or (0, None)
    n_total = info.timeline_frames
    stop = n_total if stop is None else min(stop, n_total)
    if start >= stop:
        raise VdubError(f"frame range {start}:{stop} is outside the shot (0:{n_total})")
    width, height = info.display_size
    out_width = review_width(project, width, height) if review else width
    audio = dub_audio_source(project, start / float(info.fps))
    own = False
    if renderer is None and not passthrough:
        renderer, own = build_renderer(project, progress=progress.sub(0.0, 0.3, "preparing")), True
        progress = progress.sub(0.3, 1.0, "rendering")
    n = 0
    dubber_frames = _DubberFrames(project, info) if review else None
    try:
        if renderer is not None:
            # the retrieved frames in one forward pass, not a seek per frame (docs/benchmarks.md)
            renderer.prepare(start, stop, progress=progress.sub(0.0, 0.02, "reading the retrieved frames"))
        with VideoWriter(output, fps=info.fps, width=out_width, height=height, format=fmt, audio=audio) as writer:
            # decode, render and encode overlap on three threads (bounded queues: streamed)
            with BackgroundSink(writer.write) as sink:
                for t, rgb in prefetch(iter_frames(project.target_path(), start=start, stop=stop)):
                    result = rgb if renderer is None else renderer.render(t, rgb).frame
                    if review:
                        result = review_frame(rgb, dubber_frames.at(t), result, out_width - 2 * width)
                    sink.put(result)
                    n += 1
                    progress.update(t - start + 1, stop - start, message=f"frame {t + 1}/{stop}")
    finally:
        if own:
            renderer.close()
        if dubber_frames is not None:
            dubber_frames.close()
    return n


class _DubberFrames:
    """Dubber frames as shown at each target frame (through the offset), read in order."""

    def __init__(self, project: Project, target_info) -> None:
        from vdub_studio.media import VideoReader, probe

        self._reader = VideoReader(project.dubber_path())
        self._info = probe(project.dubber_path())
        self._fps_t = float(target_info.fps)
        self._offset = dubber_offset(project)

    def at(self, t: int) -> np.ndarray | None:
        k = int(round((t / self._fps_t - self._offset) * float(self._info.fps)))
        if not 0 <= k < len(self._reader):
            return None
        return self._reader.frame(k)

    def close(self) -> None:
        self._reader.close()


def review_width(project: Project, width: int, height: int) -> int:
    """Width of a side-by-side review frame: target | dubber scaled to the target height | result."""
    from vdub_studio.media import probe

    d = probe(project.dubber_path())
    dw, dh = d.display_size
    return 2 * width + int(round(dw * height / dh))


def review_frame(original: np.ndarray, dubber: np.ndarray | None, result: np.ndarray,
                 dubber_width: int | None = None) -> np.ndarray:
    """One side-by-side review frame, each panel labelled (a black panel where the dubber is absent)."""
    import cv2

    from vdub_studio.pipeline.contact import draw_label

    h, w = original.shape[:2]
    if dubber is None:
        dw = dubber_width or w
        panel = np.zeros((h, dw, 3), np.uint8)
    else:
        dw = dubber_width or int(round(dubber.shape[1] * h / dubber.shape[0]))
        panel = cv2.resize(np.ascontiguousarray(dubber), (dw, h), interpolation=cv2.INTER_AREA)
    out = np.concatenate([original, panel, result], axis=1)
    for x, text in ((0, "original"), (w, "dubber"), (w + dw, "result")):
        draw_label(out, text, (x + 6, 18), 0.5)
    return out


@contextlib.contextmanager
def _silent_step(label: str):
    yield null_progress()


def dub(target: Path, dubber: Path, *, output: Path, script: str | None = None, dub_audio: Path | None = None,
        project_dir: Path | None = None, fmt: str = "mp4", faces: dict | None = None, english: bool = True,
        step=None) -> DubResult:
    """Run the whole pipeline: check inputs, create the project, analyse, render.

    Parameters
    ----------
    target, dubber : Path
        The actor's shot and the dubber's clip.
    output : Path
        The rendered shot.
    script : str, optional
        The dubbed script.
    dub_audio : Path, optional
        Dubbed audio replacing the dubber clip's own.
    project_dir : Path, optional
        Project folder to create or reuse; default ``OUTPUT.vdub`` beside the output.
    fmt : {"mp4", "prores", "png"}
    english : bool
        The dub is in English: with a script, forced alignment leads the lip
        events; otherwise the dubber's lips lead (the speech model is US English).
    faces : dict, optional
        ``{"target_face": choice, "dubber_face": choice}``: which face to follow
        in a clip with several (an index from the left, or an ``(x, y)`` pixel).
    step : callable, optional
        ``step(label)`` returns a context manager yielding a :class:`Progress`
        for one step (the command line draws a bar per step).

    Returns
    -------
    DubResult
    """
    step = step or _silent_step
    target, dubber, output = Path(target), Path(dubber), Path(output)
    check_inputs(target, dubber, Path(dub_audio) if dub_audio else None)
    check_output_writable(output, fmt, [("target", target), ("dubber", dubber),
                                        ("dub audio", Path(dub_audio) if dub_audio else None)])
    if project_dir is None:
        project_dir = output.with_name(output.stem + SUFFIX) if output.suffix else output.parent / (output.name + SUFFIX)
    project_dir = Path(project_dir)
    proj, created = open_or_create(project_dir, target, dubber, dub_audio=dub_audio, script=script)
    if proj.params.english_dub != english:
        proj.params = replace(proj.params, english_dub=english)
        proj.save()
    for key, choice in (faces or {}).items():
        if choice is not None and proj.extra.get(key) != (list(choice) if isinstance(choice, tuple) else choice):
            proj.extra[key] = list(choice) if isinstance(choice, tuple) else choice
            proj.save()
    try:
        with step("tracking the actor") as p:
            target_track = stages.capture(proj, "target", progress=p)
        with step("tracking the dubber") as p:
            dubber_track = stages.capture(proj, "dubber", progress=p)
        with step("synthesising the motion") as p:
            motion = synthesise_motion_stage(proj, target_track, dubber_track, progress=p)
        with step("estimating the appearance") as p:
            renderer = build_renderer(proj, target=target_track, motion=motion, progress=p)
        try:
            with step("rendering") as p:
                frames = render_project(proj, output, fmt=fmt, renderer=renderer, progress=p)
        finally:
            renderer.close()
    except BaseException:
        if created:
            with contextlib.suppress(OSError):
                shutil.rmtree(proj.folder)
        raise
    return DubResult(proj, output, frames)


def project_info(folder: Path) -> dict:
    """A summary of what a project holds, for ``vdub-studio info``."""
    from vdub_studio.core.performance import FaceTrack
    from vdub_studio.media import probe

    proj = Project.load(folder, check_media=False)
    out: dict = {"project": str(proj.folder), "target": str(proj.target_path()), "dubber": str(proj.dubber_path()),
                 "dub_audio": str(proj.dub_audio_path()), "script": proj.script or ""}
    problems = proj.media_problems()
    if problems:
        out["media_problems"] = problems
    for role in ("target", "dubber"):
        sec: dict = {}
        path = proj.target_path() if role == "target" else proj.dubber_path()
        if path.is_file():
            info = probe(path)
            sec.update(fps=float(info.fps), frames=info.timeline_frames, size=f"{info.width}x{info.height}",
                       duration_s=round(info.duration, 3), variable_frame_rate=info.is_vfr)
        tp = stages.track_path(proj, role) if not problems else None
        if tp is not None and tp.is_file():
            tr = FaceTrack.load(tp)
            sec.update(tracked_frames=tr.n_frames, valid_fraction=round(tr.valid_fraction, 4),
                       interpolated_frames=int(tr.interpolated.sum()), max_faces=int(tr.face_count.max(initial=0)))
        else:
            sec["tracked"] = False
        out[role] = sec
    if "analysis" in proj.extra:
        out["analysis"] = dict(proj.extra["analysis"])
    p = proj.params
    if p.dubber_offset_s is not None:
        out["offsets"] = {"dubber_offset_s": p.dubber_offset_s, "source": "set by the editor"}
    else:
        est = out.get("analysis", {}).get("dubber_offset_s")
        out["offsets"] = {"dubber_offset_s": "not estimated yet" if est is None else est,
                          "source": "estimated from the voice activity"}
    out["events"] = {}
    for e in proj.events:
        out["events"][e.kind.value] = out["events"].get(e.kind.value, 0) + 1
    return out
