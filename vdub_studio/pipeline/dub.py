"""The whole pipeline, as the command line runs it: dub, render, info.

``dub`` checks every input before any work, creates (or reuses) a project,
runs the stages and renders the shot with the dubbed audio. On any error it
removes what it created, so a failed run leaves no partial output.
"""

from __future__ import annotations

import contextlib
import os
import threading
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np

from vdub_studio.core.consent import consent_warning
from vdub_studio.core.errors import MediaError, NoFaceError, ProjectError, VdubError
from vdub_studio.core.performance import FaceTrack
from vdub_studio.core.progress import Progress, null_progress
from vdub_studio.core.project import PROJECT_FILE, SUFFIX, Project, face_choice
from vdub_studio.core.safety import (CreatedPaths, Output, OutputError, check_not_source, check_outputs, is_within,
                                     same_path)
from vdub_studio.core.timecode import frame_to_timecode, timecode_to_frame
from vdub_studio.media import AudioSource, VideoReader, VideoWriter, iter_frames, probe, read_audio
from vdub_studio.media.decode import iter_video_frames
from vdub_studio.media.encode import FORMAT_SUFFIXES, is_sequence
from vdub_studio.media.timecode import source_timecode
from vdub_studio.pipeline import burnin, graph, stages, timing
from vdub_studio.pipeline.appearance import ShotRenderer
from vdub_studio.pipeline.contact import draw_label
from vdub_studio.pipeline.cuts import check_cuts, project_cuts, record_cuts, refuse_cuts
from vdub_studio.pipeline.footage import footage_info
from vdub_studio.pipeline.frame_edit import can_edit, render_into
from vdub_studio.pipeline.motion import MotionResult
from vdub_studio.pipeline.projects import DubResult, open_or_create
from vdub_studio.pipeline.provenance import publish_provenance
from vdub_studio.pipeline.shots import dub_parts
from vdub_studio.pipeline.signing import credentials as signing_credentials
from vdub_studio.pipeline.streams import BackgroundSink, prefetch

__all__ = ["DubResult", "EXPORT_SUFFIXES", "analyse", "build_renderer", "check_inputs", "check_output_not_input",
           "check_output_writable", "dub", "dub_audio_source", "dub_start", "dubber_offset", "open_or_create",
           "output_spec", "project_info", "project_inputs", "render_project", "review_frame", "review_width",
           "size_note", "timing_info"]


#: What the user is told each movie format is (for messages).
CODEC_NAMES = {"mp4": "H.264", "prores": "ProRes", "prores4444": "ProRes 4444", "dnxhr": "DNxHR"}
#: File suffixes of every format a project is rendered or exported in.
EXPORT_SUFFIXES: dict[str, tuple[str, ...]] = {**FORMAT_SUFFIXES, "curves_csv": (".csv",), "livelink_csv": (".csv",)}


def output_spec(path: Path, fmt: str, label: str = "output") -> Output:
    """The :class:`~vdub_studio.core.safety.Output` of a render or export in format ``fmt``."""
    return Output(Path(path), label, folder=is_sequence(fmt), suffixes=EXPORT_SUFFIXES.get(fmt))


def project_inputs(project: Project) -> list[tuple[str, Path]]:
    """The media a project reads, as ``(role, path)`` pairs."""
    refs = [("target clip", project.target_path())]
    if project.dubber is not None:
        refs.append(("dubber clip", project.dubber_path()))
    if project.dub_audio is not None:
        refs.append(("dub audio", project.dub_audio_path()))
    return refs


def check_output_not_input(output: Path, inputs) -> None:
    """Raise :class:`~vdub_studio.core.safety.OutputError` if ``output`` is one of ``inputs``.

    ``inputs`` is ``(role, path)`` pairs or a :class:`Project` (its media, its
    folder and the folder's own files), so an export can never overwrite what it reads.
    """
    projects = []
    if isinstance(inputs, Project):
        inputs, projects = project_inputs(inputs), [inputs.folder]
    check_not_source(Output(Path(output), "output"), inputs=inputs, projects=projects)


def check_output_writable(output: Path, fmt: str, inputs=(), *, overwrite: bool = False,
                          label: str = "output") -> None:
    """Refuse, before any work, an output that cannot be written or would destroy something.

    ``inputs`` (``(role, path)`` pairs or a :class:`Project`) are what the output
    must not be or hold; an existing file is replaced only with ``overwrite``
    (see :func:`~vdub_studio.core.safety.check_outputs`).
    """
    projects = []
    if isinstance(inputs, Project):
        inputs, projects = project_inputs(inputs), [inputs.folder]
    check_outputs([output_spec(output, fmt, label)], inputs=inputs, projects=projects, overwrite=overwrite)


def check_inputs(target: Path, dubber: Path | None, dub_audio: Path | None) -> None:
    """Probe every input and raise a clear :class:`MediaError` for the first unusable one.

    Without a ``dubber`` clip (an audio-driven dub) the ``dub_audio`` stem is required.
    """
    probe(target).check_complete()
    if dubber is None and dub_audio is None:
        raise MediaError("give the dubber clip, or the dub audio alone with --dub-audio (audio-driven dub)")
    dub_info = probe(dubber) if dubber is not None else None
    if dub_info is not None:
        dub_info.check_complete()
    if dub_audio is not None:
        samples, _ = read_audio(dub_audio, rate=16000)
        if samples.size == 0:
            raise MediaError(f"the dub audio {dub_audio} is empty")
    elif not dub_info.has_audio:
        raise MediaError(f"the dubber clip {dubber} has no audio track; give the dubbed audio with --dub-audio")


def analyse(project: Project, *, save: bool = True, apply_events: bool = True,
            progress: Progress | None = None) -> dict:
    """Run every analysis stage of the project (cached) and return their results by name.

    A thin form of :func:`~vdub_studio.pipeline.graph.analyse_shot` (which
    keeps the summary, and saves with ``save``): ``{"target_track",
    "dubber_track", "motion", "state", "summary"}``, ``state`` the whole
    :class:`~vdub_studio.pipeline.graph.ShotState`.
    """
    state, summary = graph.analyse_shot(project, options=graph.RunOptions(apply_events=apply_events), save=save,
                                        progress=progress)
    return {"target_track": state.target_track, "dubber_track": state.dubber_track, "motion": state.motion,
            "state": state, "summary": summary}


def build_renderer(project: Project, *, target: FaceTrack | None = None, dubber: FaceTrack | None = None,
                   motion: MotionResult | None = None, progress: Progress | None = None,
                   **options) -> ShotRenderer:
    """A :class:`~vdub_studio.pipeline.appearance.ShotRenderer` for the project (stages cached).

    Missing pieces (tracks, motion) are computed; the motion is recomputed from
    the project's stored events without detecting new ones
    (:func:`~vdub_studio.pipeline.graph.shot_renderer`). ``options`` go to the
    renderer (``cache_bytes``).
    """
    if motion is not None and target is not None:
        state = graph.ShotState.of_motion(motion, target, dubber, target_fps=float(probe(project.target_path()).fps))
    else:
        state = graph.of_tracks(project, target, dubber)
    return graph.shot_renderer(project, state, progress=progress, **options)


def dubber_offset(project: Project) -> float:
    """Where the dubber clip starts on the target timeline, in seconds (see :mod:`vdub_studio.pipeline.timing`)."""
    if project.dubber is None:  # audio-driven: no dubber clip; the dub's tiers sit where the stem does
        return dub_start(project)
    return float(timing.placement(project).dubber_start_s)


def dub_start(project: Project) -> float:
    """Where the dub's sample 0 sits on the target timeline, in seconds (a stem is never moved)."""
    return float(timing.dub_start(project)[0])


def dub_audio_source(project: Project, start_s: float = 0.0):
    """The dubbed audio as it sounds in the output from ``start_s`` on the target timeline.

    The file is streamed as it is, its samples untouched: where the dub starts
    later than ``start_s`` silence comes first, where it started earlier its
    samples before ``start_s`` are not played (docs/architecture.md, "Timing").
    """
    return AudioSource.from_file(project.dub_audio_path(), skip_s=start_s - dub_start(project))


def render_project(project: Project, output: Path, *, fmt: str = "mp4",
                   frame_range: tuple[int, int | None] | None = None,
                   renderer=None, passthrough: bool = False, review: bool = False,
                   progress: Progress | None = None, crf: int | None = None, overwrite: bool = True,
                   burn_in: bool = False, provenance: bool = True) -> int:
    """Render the project's shot with the dubbed audio; return the number of frames written.

    Frames are streamed: decoded, rendered and encoded one at a time. The
    output is written under a temporary name and renamed when complete.

    Parameters
    ----------
    project : Project
    output : Path
    fmt : {"mp4", "prores", "prores4444", "dnxhr", "png", "png16", "exr"}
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
    crf : int, optional
        H.264 quality of an MP4 (lower is better and larger); None: the writer's default.
    overwrite : bool
        Whether ``output`` may replace a file that exists when it is finished (the
        command line's ``--overwrite``; it checks before any work, this at the end).
    burn_in : bool
        Draw each frame's SMPTE timecode (the target's source timecode, else from
        00:00:00:00) and frame number at the foot of each panel (:mod:`vdub_studio.pipeline.burnin`).
    provenance : bool
        Sign the finished output with its content credentials
        (:mod:`~vdub_studio.pipeline.provenance`); False only when the user
        asked for an unsigned export (``--no-provenance``).
    """
    progress = progress or null_progress()
    check_output_not_input(output, project)
    info = probe(project.target_path())
    info.check_complete()
    start, stop = frame_range or (0, None)
    n_total = info.timeline_frames
    asked = f"{start}:{'' if stop is None else stop}"
    stop = n_total if stop is None else min(stop, n_total)
    if start >= stop:
        raise VdubError(f"frame range {asked} is outside the shot, which has frames 0:{n_total}")
    width, height = info.display_size
    out_width = review_width(project, width, height) if review else width
    creds = signing_credentials() if provenance else None  # a bad certificate is said before any work
    audio = dub_audio_source(project, start / float(info.fps))
    own = False
    if renderer is None and not passthrough:
        renderer, own = build_renderer(project, progress=progress.sub(0.0, 0.3, "preparing")), True
        progress = progress.sub(0.3, 1.0, "rendering")
    n = 0
    dubber_frames = _DubberFrames(project, info) if review else None
    tc_start = burnin.start_frame(project.target_path()) if burn_in else 0
    dw = out_width - 2 * width
    panels = [(0, width), (width, dw), (width + dw, width)] if review else None
    prepared = None
    try:
        if renderer is not None:
            # the retrieved frames in one forward pass, not a seek per frame (docs/benchmarks.md), on a thread
            # of its own beside the export: a frame that needs one not read yet waits for the pass
            prepared = renderer.prepare_beside(start, stop)
        quality = {"crf": int(crf)} if crf is not None and fmt == "mp4" else {}
        # the picture stays in the decoder's format; only the mouth's box goes through RGB
        in_place = not (review or burn_in) and fmt != "png" and can_edit(info.pix_fmt, info.rotation)
        with VideoWriter(output, fps=info.fps, width=out_width, height=height, format=fmt, audio=audio,
                         overwrite=overwrite, colour=info.colour, timecode=output_timecode(project, start),
                         **quality) as writer:
            # decode, render and encode overlap on three threads (bounded queues: streamed)
            with BackgroundSink(writer.write_frame if in_place else writer.write) as sink:
                if in_place:
                    frames = iter_video_frames(project.target_path(), start=start, stop=stop)
                else:
                    frames = iter_frames(project.target_path(), start=start, stop=stop)
                for t, picture in prefetch(frames):
                    if in_place:
                        if renderer is not None:
                            render_into(renderer, t, picture)
                        result = picture
                    else:
                        result = picture if renderer is None else renderer.render(t, picture).frame
                    if review:
                        result = review_frame(picture, dubber_frames.at(t), result, dw)
                    if burn_in:
                        result = burnin.burn_in(result, burnin.caption(t, info.fps, tc_start), panels)
                    sink.put(result)
                    n += 1
                    progress.update(t - start + 1, stop - start, message=f"frame {t + 1}/{stop}")
    finally:
        if prepared is not None:
            prepared.close()
        if own:
            renderer.close()
        if dubber_frames is not None:
            dubber_frames.close()
    if creds is not None:
        publish_provenance(project, output, fmt, frames=(start, start + n), altered=renderer is not None,
                           review=review, x_offset=out_width - width, creds=creds)
    return n


def output_timecode(project: Project, start: int) -> str | None:
    """Start timecode of an output that begins at target frame ``start``: the source's, moved on by ``start``.

    Drop-frame is kept as the source labels it (``;`` before the frames); None
    when the target carries no timecode (or a malformed one).
    """
    tc = source_timecode(project.target_path())
    if not tc:
        return None
    fps = probe(project.target_path()).fps
    try:
        return frame_to_timecode(timecode_to_frame(tc, fps) + int(start), fps, drop_frame=";" in tc)
    except ValueError:
        return None


class _DubberFrames:
    """Dubber frames as shown at each target frame (through the offset), read in order."""

    def __init__(self, project: Project, target_info) -> None:
        self._reader = None
        if project.dubber is None:  # audio-driven: no dubber picture (a black panel)
            return
        self._reader = VideoReader(project.dubber_path())
        self._info = probe(project.dubber_path())
        self._fps_t = float(target_info.fps)
        self._offset = dubber_offset(project)

    def at(self, t: int) -> np.ndarray | None:
        if self._reader is None:
            return None
        k = int(round((t / self._fps_t - self._offset) * float(self._info.fps)))
        if not 0 <= k < len(self._reader):
            return None
        return self._reader.frame(k)

    def close(self) -> None:
        if self._reader is not None:
            self._reader.close()


def review_width(project: Project, width: int, height: int) -> int:
    """Width of a side-by-side review frame: target | dubber scaled to the target height | result."""
    if project.dubber is None:
        return 3 * width
    d = probe(project.dubber_path())
    dw, dh = d.display_size
    return 2 * width + int(round(dw * height / dh))


def review_frame(original: np.ndarray, dubber: np.ndarray | None, result: np.ndarray,
                 dubber_width: int | None = None) -> np.ndarray:
    """One side-by-side review frame, each panel labelled (a black panel where the dubber is absent)."""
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


def _default_project_dir(output: Path) -> Path:
    """``OUTPUT.vdub`` beside the output."""
    return output.with_name(output.stem + SUFFIX) if output.suffix else output.parent / (output.name + SUFFIX)


@contextlib.contextmanager
def _silent_step(label: str):
    yield null_progress()


def dub(target: Path, dubber: Path | None, *, output: Path, script: str | None = None, dub_audio: Path | None = None,
        project_dir: Path | None = None, fmt: str = "mp4", faces: dict | None = None, english: bool = True,
        review: Path | None = None, burn_in: bool = False, overwrite: bool = False, script_path: Path | None = None,
        offset: float | str | None = None, cuts: str = "refuse", step=None, warn=None,
        provenance: bool = True, target_script: str | None = None,
        target_script_path: Path | None = None) -> DubResult:
    """Run the whole pipeline: check inputs and outputs, create the project, analyse, render.

    Nothing of the user's is touched: every output is checked before any work
    (:func:`~vdub_studio.core.safety.check_outputs`), and on any error or cancel
    exactly what this run created is removed (:class:`~vdub_studio.core.safety.CreatedPaths`):
    the project folder when it was new (only its new entries when it was an empty
    folder), the folders made for the outputs, the outputs themselves.

    Parameters
    ----------
    target, dubber : Path
        The actor's shot and the dubber's clip. Without a dubber clip (None) the dub
        is audio-driven: ``dub_audio`` alone moves the mouth (:mod:`vdub_studio.pipeline.audio_motion`).
    output : Path
        The rendered shot.
    script : str, optional
        The dubbed script.
    dub_audio : Path, optional
        Dubbed audio replacing the dubber clip's own.
    project_dir : Path, optional
        Project folder to create or reuse; default ``OUTPUT.vdub`` beside the output. A
        folder that exists must hold a project for the same media, or be empty.
    fmt : {"mp4", "prores", "prores4444", "dnxhr", "png", "png16", "exr"}
    english : bool
        The dub is in English: with a script, forced alignment leads the lip
        events; otherwise the dubber's lips lead (the speech model is US English).
    faces : dict, optional
        ``{"target_face": choice, "dubber_face": choice}``: which face to follow
        in a clip with several (an index from the left, counting from 0, or an ``(x, y)`` pixel).
    review : Path, optional
        Also write a side-by-side review render (MP4) there.
    burn_in : bool
        Burn each frame's timecode and frame number into the review render.
    overwrite : bool
        Existing output files may be replaced (else they are refused before any work).
    script_path : Path, optional
        The file the script was read from (it must not be an output).
    offset : float or "auto", optional
        Place the dubber clip at this many seconds on the target timeline
        (``"auto"``: the suggestion that lines the dub up with the actor's
        speech, refused at low confidence). None: the take's place in the stem,
        or 0 without a stem (:mod:`vdub_studio.pipeline.timing`).
    cuts : {"refuse", "split"}
        What to do with a hard cut in the target (:mod:`vdub_studio.pipeline.shots`);
        a cut in the dubber's take is always refused.
    target_script, target_script_path : str and Path, optional
        What the actor says in the shot, and the file it was read from: an
        audio-driven dub aligns the actor's own phones with it.
    step : callable, optional
        ``step(label)`` returns a context manager yielding a :class:`Progress`
        for one step (the command line draws a bar per step).
    warn : callable, optional
        ``warn(sentence)`` is told what the user should know (several faces, an unused script,
        no consent record).
    provenance : bool
        Sign the outputs with their content credentials (False: ``--no-provenance``).

    Returns
    -------
    DubResult
    """
    step = step or _silent_step
    warn = warn or (lambda _msg: None)
    target, output = Path(target), Path(output)
    dubber = Path(dubber) if dubber is not None else None
    dub_audio = Path(dub_audio) if dub_audio else None
    check_inputs(target, dubber, dub_audio)
    if dubber is None and offset is not None:
        raise VdubError("--offset places the dubber clip; an audio-driven dub has none, and its stem is never moved")
    if dub_audio is not None and dubber is not None:
        if offset == "auto":
            raise VdubError("--offset auto: the dub stem is conformed to the picture and is not moved; "
                            "the take is placed in it (or give --offset SECONDS to place the take by hand)")
        timing.check_take(target, dubber, dub_audio, match=offset is None)   # before any work
    if project_dir is None:
        project_dir = _default_project_dir(output)
    project_dir = Path(project_dir)
    inputs = [("target clip", target), ("dubber clip", dubber), ("dub audio", dub_audio)]
    if script_path is not None and script_path.is_file():
        inputs.append(("script", script_path))
    if target_script_path is not None and target_script_path.is_file():
        inputs.append(("target script", target_script_path))
    outputs = [output_spec(output, fmt, "-o")] + ([output_spec(review, "mp4", "--review")] if review else [])
    check_outputs(outputs, inputs=inputs, projects=[project_dir], overwrite=overwrite)
    if provenance:
        signing_credentials()  # a configured certificate that cannot sign is said before any work
    for out in outputs:
        if same_path(out.path, project_dir) or (out.folder and is_within(project_dir, out.path)):
            raise OutputError(f"{out.label} {out.path} is the project folder; choose another output or --project")
    # one continuous shot each: to split the target its cuts are needed before any work; otherwise the
    # captures find them in their own passes over the clips, and a cut is refused right after its capture
    found = check_cuts(target, dubber, policy=cuts) if cuts == "split" else None
    if found:   # each part is a shot of its own
        if review is not None:
            raise VdubError("--review renders one shot; with --cuts split render a shot's project with "
                            "`render --review`")
        return dub_parts(target, dubber, found, output=output, script=script, dub_audio=dub_audio,
                         folder=project_dir, fmt=fmt, faces=faces, english=english, offset=offset, step=step,
                         provenance=provenance)
    created = CreatedPaths()
    try:
        proj = _open_or_create_recorded(project_dir, target, dubber, dub_audio=dub_audio, script=script,
                                        created=created, target_script=target_script)
        if found is not None:
            record_cuts(proj, "target", found)   # checked above: analysis does not decode the clip again for them
        if proj.params.english_dub != english:
            proj.params = replace(proj.params, english_dub=english)
            proj.save()
        chosen = {key.removesuffix("_face"): face_choice(c) for key, c in (faces or {}).items() if c is not None}
        if any(proj.face(role) != c for role, c in chosen.items()):
            proj.update(**{f"{role}_face": c for role, c in chosen.items()})
            proj.save()
        if offset is not None:
            before = proj.params.dubber_offset_s
            timing.apply_offset_request(proj, offset)
            if proj.params.dubber_offset_s != before:
                proj.save()
        for out in outputs:
            created.mkdir(out.path.parent)
        note = size_note(*probe(target).display_size, fmt)
        if note:
            warn(note)
        # the dubber's take is tracked on a thread of its own beside the actor's shot: each tracker keeps
        # about one core busy, and the machine may have two (docs/benchmarks.md)
        ahead = _CaptureAhead(proj, "dubber") if proj.dubber is not None else None
        try:
            with step("tracking the actor") as p:
                state = _captured(proj, "target", target, found is None,
                                  lambda: graph.run(proj, until="capture_target", progress=p))
            _say_faces(state.target_track, "target", (faces or {}).get("target_face"), warn,
                       stages.speaker_record(proj, "target"))
            if ahead is not None:
                with step("tracking the dubber") as p:
                    state = _captured(proj, "dubber", dubber, found is None,
                                      lambda: ahead.join(p) or graph.run(proj, until="capture_dubber", state=state,
                                                                         progress=p))
        finally:
            if ahead is not None:
                ahead.stop()
        if proj.dubber is not None:
            _say_faces(state.dubber_track, "dubber", (faces or {}).get("dubber_face"), warn,
                       stages.speaker_record(proj, "dubber"))
        with step("synthesising the motion") as p:
            state, summary = graph.analyse_shot(proj, state=state, progress=p)
        for sentence in summary.get("warnings", []):
            warn(str(sentence))
        with step("estimating the appearance") as p:
            renderer = graph.shot_renderer(proj, state, progress=p)
        # the renderer keeps what it reads; the rest of the analysis (the dubber's track:
        # 17 kB a frame) is let go before the frames are rendered (docs/benchmarks.md, "Long shots")
        del state
        try:
            for out, is_review in [(output, False)] + ([(review, True)] if review else []):
                existed = out.exists()
                with step("review render" if is_review else "rendering") as p:
                    frames_written = render_project(proj, out, fmt="mp4" if is_review else fmt, renderer=renderer,
                                                    review=is_review, progress=p, overwrite=overwrite,
                                                    burn_in=burn_in and is_review, provenance=provenance)
                if not existed:
                    created.add(out)
                if not is_review:
                    frames = frames_written
        finally:
            renderer.close()
    except BaseException:
        created.remove()
        raise
    if consent_warning(proj.consent):  # said once the outputs exist, so that an error stays one line
        warn(consent_warning(proj.consent))
    return DubResult(proj, output, frames)


class _CaptureAhead:
    """The capture of ``role`` (kept in the project's ``arrays/``) on a thread of its own, started at once;
    :meth:`join` waits for it (re-raising its error), :meth:`stop` cancels it and waits."""

    def __init__(self, proj: Project, role: str) -> None:
        self._progress = Progress()
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, args=(proj, role), name=f"vdub-capture-{role}",
                                        daemon=True)
        self._thread.start()

    def _run(self, proj: Project, role: str) -> None:
        try:
            stages.capture(proj, role, progress=self._progress)
        except BaseException as exc:   # handed to join()
            self._error = exc

    def join(self, progress: Progress) -> None:
        while self._thread.is_alive():
            self._thread.join(timeout=0.2)
            progress.check()   # a cancel (Ctrl-C) of the step stops the wait; stop() then stops the capture
        if self._error is not None:
            raise self._error

    def stop(self) -> None:
        self._progress.cancel()
        self._thread.join(timeout=60)


def _captured(proj: Project, role: str, path: Path, check: bool, run):
    """``run()`` (a capture), then, with ``check``, refuse the clip if the capture's pass found a cut in it
    (also when it found no face: the cut is the better reason)."""
    try:
        state = run()
    except NoFaceError:
        if check:
            refuse_cuts(role, path, project_cuts(proj, role))
        raise
    if check:
        refuse_cuts(role, path, project_cuts(proj, role))
    return state


def _open_or_create_recorded(project_dir: Path, target: Path, dubber: Path | None, *, dub_audio, script,
                             created: CreatedPaths, target_script: str | None = None) -> Project:
    """:func:`open_or_create`, recording in ``created`` what a new project added to the disk."""
    if (project_dir / PROJECT_FILE).is_file():
        return open_or_create(project_dir, target, dubber, dub_audio=dub_audio, script=script,
                              target_script=target_script)[0]
    before = os.listdir(project_dir) if project_dir.is_dir() else []
    if before:  # refused by Project.create too; said here before anything is made
        raise ProjectError(f"cannot create a project in {project_dir}: the folder holds other files and no "
                           "project; choose a new or empty folder with --project")
    created.mkdir(project_dir)  # removed at the end of a failed run only if nothing else is in it
    created.add_project_entries(project_dir)  # project.json, arrays/, cache/ of this run
    return open_or_create(project_dir, target, dubber, dub_audio=dub_audio, script=script,
                          target_script=target_script)[0]


def size_note(width: int, height: int, fmt: str) -> str | None:
    """What the user should know when ``fmt`` cannot keep an odd frame size (None when it can)."""
    if is_sequence(fmt) or (width % 2 == 0 and height % 2 == 0):
        return None
    return (f"{CODEC_NAMES.get(fmt, fmt)} needs even frame sizes: the {width}x{height} shot is written "
            f"as {width + width % 2}x{height + height % 2} (last column/row repeated); --format png keeps "
            f"{width}x{height}")


def _say_faces(track, role: str, choice, warn, speaker: dict | None = None) -> None:
    """Tell the user which face is dubbed when the clip shows several (the speaking one, found how clearly)."""
    n = int(track.face_count.max(initial=0))
    if n < 2:
        return
    if choice is None and speaker:
        scores = ", ".join("?" if v is None else f"{v:.2f}" for v in speaker.get("scores", []))
        which = (f"the speaking face, face {speaker['face']} from the left (its mouth against the clip's own "
                 f"dialogue; correlation of each face from the left: {scores})")
    else:
        which = "the largest face" if choice is None else (
            f"face {choice} from the left" if isinstance(choice, int) else f"the face at {choice[0]:g},{choice[1]:g}")
    flag = "--target-face" if role == "target" else "--dubber-face"
    warn(f"the {role} clip shows up to {n} faces; following {which} (choose another with {flag} N, "
         f"counting from 0 from the left, or {flag} X,Y)")


def timing_info(proj: Project) -> dict:
    """Where the dub and the dubber clip sit, and the (never applied) suggestion, for ``info``."""
    try:
        out = timing.placement_summary(proj)
    except MediaError as exc:
        out = {"placement": f"cannot place the dubber: {exc}"}
    out["offset_source"] = "set by the editor" if proj.params.dubber_offset_s is not None else "automatic"
    s = timing.suggest_offset(proj)
    out["suggested_offset_s"] = "none" if s.offset_s is None else s.offset_s
    out["suggestion_confidence"] = s.confidence
    out["suggestion"] = s.note or (f"apply with --offset auto (confidence at least {timing.MIN_SUGGESTION_CONFIDENCE})"
                                   if s.usable else "")
    return out


def project_info(folder: Path) -> dict:
    """A summary of what a project holds, for ``vdub-studio info``."""
    proj = Project.load(folder, check_media=False)
    out: dict = {"project": str(proj.folder), "target": str(proj.target_path()),
                 "dubber": str(proj.dubber_path()) if proj.dubber is not None else "none (audio-driven)",
                 "dub_audio": str(proj.dub_audio_path()), "script": proj.script or ""}
    if proj.dubber is None:
        an = graph.stored_summary(proj)
        out["motion"] = {"source": "audio-driven (the dub stem alone moves the mouth)",
                         "phones": an.get("audio_phones", "not analysed yet"),
                         "reliability": an.get("audio_reliability", "not analysed yet"),
                         "target_script": proj.target_script or ""}
    problems = proj.media_problems()
    if problems:
        out["media_problems"] = problems
    for role in ("target", "dubber") if proj.dubber is not None else ("target",):
        sec: dict = {}
        path = proj.target_path() if role == "target" else proj.dubber_path()
        if path.is_file():
            info = probe(path)
            sec.update(fps=float(info.fps), frames=info.timeline_frames, size=f"{info.width}x{info.height}",
                       duration_s=round(info.duration, 3), variable_frame_rate=info.is_vfr)
        tr = stages.load_track(proj, role) if not problems else None
        if tr is not None:
            sec.update(tracked_frames=tr.n_frames, valid_fraction=round(tr.valid_fraction, 4),
                       interpolated_frames=int(tr.interpolated.sum()), max_faces=int(tr.face_count.max(initial=0)))
        else:
            sec["tracked"] = False
        speaker = stages.speaker_record(proj, role)
        if speaker:
            sec["speaker"] = speaker   # the face chosen as speaking, and every score
        out[role] = sec
    target_track = stages.load_track(proj, "target") if not problems else None
    if target_track is not None:
        out["footage"] = footage_info(proj, target_track)
    summary = graph.stored_summary(proj)
    if summary:
        out["analysis"] = summary
    if proj.dubber is None:
        out["timing"] = {"placement": "the stem is conformed to the picture (never shifted); no dubber clip"}
    else:
        out["timing"] = timing_info(proj) if not problems else {"placement": "media missing"}
    if not problems:
        for role in ("target", "dubber") if proj.dubber is not None else ("target",):
            frames = project_cuts(proj, role, store=False)
            out[role]["cuts"] = frames if frames else "none"
    out["events"] = {}
    for e in proj.events:
        out["events"][e.kind.value] = out["events"].get(e.kind.value, 0) + 1
    return out
