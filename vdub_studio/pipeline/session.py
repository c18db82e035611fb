"""The editing session: everything the editor shows and changes, without Qt.

A :class:`Session` owns an open project and what has been computed for it:
the face tracks, the dubbed audio, and the cache of composited preview frames.
The GUI drives it from worker threads; its methods are safe to call from one
worker at a time per method family (previews from the preview worker, jobs
from the job worker). Edits go through :meth:`apply` / :meth:`revert` with the
Qt-free commands of :mod:`vdub_studio.core.commands`, which report the frames
they touched; only those previews are invalidated.

A worker computes from a document snapshot (``doc=``, ``Project.snapshot()``
taken on the GUI thread when the job was asked for), never from the live
project: a preview, an export, the metrics and an analysis each work on a
private project holding that snapshot (``Project.of``) and on the renderer's
view of it (``ShotRenderer.with_document``). Without ``doc`` (scripts, one
thread) the document of the moment of the call is used.
"""

from __future__ import annotations

import json
import threading
from collections import OrderedDict
from dataclasses import asdict
from pathlib import Path

import numpy as np

from vdub_studio.core.commands import Aspect, Change, Command, Document, FrameRange
from vdub_studio.core.errors import Cancelled, MediaError, VdubError
from vdub_studio.core.events import LipEvent
from vdub_studio.core.performance import FaceTrack
from vdub_studio.core.progress import Progress, null_progress
from vdub_studio.core.project import MethodParams, Project, ProjectSnapshot, change_effect
from vdub_studio.core.timebase import Timebase
from vdub_studio.media import MediaInfo, VideoReader, probe, read_audio
from vdub_studio.pipeline import dub, graph, stages
from vdub_studio.pipeline.appearance import ShotRenderer
from vdub_studio.pipeline.editing import AnalysisHandoff, MotionView, motion_view
from vdub_studio.pipeline.exports import write_curves_csv, write_livelink_csv
from vdub_studio.pipeline.graph import ShotState
from vdub_studio.pipeline.metrics import composite_quality
from vdub_studio.pipeline.motion import MotionResult, cached_alignment, update_motion
from vdub_studio.speech.align import SpeechAlignment

#: Composited preview frames kept in memory (about 60 MB at 512x512).
PREVIEW_CACHE_FRAMES = 80


class Session:
    """An open project with its computed state.

    Parameters
    ----------
    project : Project
        The project to edit.
    """

    def __init__(self, project: Project) -> None:
        self.project = project
        self.target_info: MediaInfo = probe(project.target_path())
        # an audio-driven project has no dubber clip (pipeline/audio_motion.py)
        self.dubber_info: MediaInfo | None = probe(project.dubber_path()) if project.dubber is not None else None
        self.timebase: Timebase = self.target_info.timebase
        self.document = Document(project, self.timebase)
        self.target_track: FaceTrack | None = self._load_track("target")
        self.dubber_track: FaceTrack | None = self._load_track("dubber") if project.dubber is not None else None
        self._readers: dict[str, VideoReader] = {}
        self._reader_lock = threading.Lock()
        self._audio: dict[int | None, tuple[np.ndarray, int]] = {}
        self._previews: OrderedDict[int, np.ndarray] = OrderedDict()
        self._preview_lock = threading.Lock()
        self._renderer: ShotRenderer | None = None
        self._renderer_lock = threading.Lock()
        #: The last analysis's results and the inputs its motion was computed from, until the renderer takes them.
        self._analysed: tuple[ShotState, str] | None = None
        #: The document as the last edit left it: what a refresh on the worker computes from.
        self._snapshot: ProjectSnapshot | None = None
        #: The last analysis's summary (``{}`` before one; ``pipeline.graph.analysis_summary``).
        self.summary: dict = graph.stored_summary(project)
        self.revision = 0

    # ------------------------------------------------------------ opening
    @classmethod
    def open(cls, folder: str | Path, *, recover: bool = False) -> "Session":
        """Open the project in ``folder`` (see :meth:`Project.load`)."""
        return cls(Project.load(folder, recover=recover))

    def _load_track(self, role: str) -> FaceTrack | None:
        return stages.load_track(self.project, role)

    @property
    def analysed(self) -> bool:
        """Whether both faces have been captured (the actor's alone in an audio-driven project)."""
        return self.target_track is not None and (self.dubber_track is not None or self.project.dubber is None)

    # ------------------------------------------------------------ media
    def reader(self, role: str) -> VideoReader:
        """A random-access :class:`~vdub_studio.media.VideoReader` of "target" or "dubber"."""
        with self._reader_lock:
            if role not in self._readers:
                path = self.project.target_path() if role == "target" else self.project.dubber_path()
                self._readers[role] = VideoReader(path)
            return self._readers[role]

    def clip_frame(self, role: str, k: int) -> np.ndarray:
        """Frame ``k`` of the "target" or "dubber" clip itself (clamped to the clip)."""
        reader = self.reader(role)
        with self._reader_lock:
            return reader.frame(int(np.clip(k, 0, len(reader) - 1)))

    def source_frame(self, role: str, t: int, *, doc: ProjectSnapshot | None = None) -> np.ndarray:
        """Frame ``t`` of the target, or the dubber frame shown at target frame ``t`` in ``doc`` (None: now).

        An audio-driven project has no dubber picture: its dubber frame is black.
        """
        if role == "dubber" and (self.project.snapshot() if doc is None else doc).dubber is None:
            return np.zeros((self.target_info.height, self.target_info.width, 3), np.uint8)
        reader = self.reader(role)
        if role == "dubber":
            t = self.dubber_index(t, doc=doc)
        with self._reader_lock:
            return reader.frame(int(np.clip(t, 0, len(reader) - 1)))

    def dubber_offset(self, *, doc: ProjectSnapshot | None = None) -> float:
        """Where the dubber clip starts on the target timeline in ``doc`` (None: now), in seconds (matched, set, or 0).

        A take that cannot be placed shows from 0 here; the analysis reports why.
        """
        try:
            return dub.dubber_offset(self.project if doc is None else self._work(doc))
        except MediaError:
            return 0.0

    def dub_start(self) -> float:
        """Where the dub's sample 0 sits on the target timeline, in seconds (a stem never moves)."""
        return dub.dub_start(self.project)

    def dubber_index(self, t: int, *, doc: ProjectSnapshot | None = None) -> int:
        """The dubber frame shown at target frame ``t`` in ``doc`` (None: now; clamped to the dubber clip; ``t`` without one)."""
        if self.dubber_info is None:
            return int(t)
        tt = t / float(self.timebase.fps) - self.dubber_offset(doc=doc)
        return int(np.clip(round(tt * float(self.dubber_info.fps)), 0, self.dubber_info.timeline_frames - 1))

    def dub_audio(self, rate: int | None = None) -> tuple[np.ndarray, int]:
        """The dubbed audio as mono float32 (``rate=None``: its own rate, for playback)."""
        if rate not in self._audio:
            self._audio[rate] = read_audio(self.project.dub_audio_path(), rate=rate, mono=True)
        return self._audio[rate]

    # ------------------------------------------------------------ edits
    def apply(self, command: Command) -> FrameRange:
        """Do ``command`` on the project, update the motion where it changed, drop those previews.

        The same as :meth:`edit` followed by :meth:`refresh`.
        """
        return self.refresh(*self.edit(command))

    def revert(self, command: Command) -> FrameRange:
        """Undo ``command``, update the motion where it changed, drop those previews."""
        return self.refresh(*self.edit(command, undo=True))

    def edit(self, command: Command, *, undo: bool = False) -> tuple[MethodParams, Change]:
        """Change the project only (fast: safe on the GUI thread); return what :meth:`refresh` needs.

        Returns
        -------
        (params_before, change) : (MethodParams, Change)
        """
        before = self.project.params
        change = command.undo(self.document) if undo else command.do(self.document)
        self._snapshot = self.project.snapshot()   # what the refresh computes from (never the live project)
        return before, change

    def refresh(self, params_before: MethodParams, change: Change) -> FrameRange:
        """Bring the result up to date after :meth:`edit` (slow part: run it off the GUI thread).

        What is redone follows what changed: a new teeth frame rebuilds the
        teeth proxies; a parameter the renderer reads per frame (its
        ``effect`` is ``render``, :func:`~vdub_studio.core.project.param_effect`)
        only drops the previews; events, curves and other parameters bring the
        motion up to date (locally, over the whole shot, or rebuilt, by the
        largest effect among the parameters that changed). Returns the frames
        whose result may differ, the edit's own frames widened by the retrieval
        window and the detail smoothing. The motion is computed from the
        document as the last :meth:`edit` left it (``Project.snapshot``), not
        from the live project, which the GUI thread may be editing again.
        """
        if Aspect.TEETH in change.aspects:
            self.invalidate_interior()
        motion_aspects = change.aspects & {Aspect.EVENTS, Aspect.PARAMS, Aspect.CURVES}
        doc = self._snapshot or self.project.snapshot()
        effect = change_effect(params_before, doc.params)
        if not motion_aspects or (motion_aspects == {Aspect.PARAMS} and effect in (None, "render")):
            self.invalidate(change.frames)
            return change.frames
        return self._after_edit(doc, change.frames, effect)

    def _after_edit(self, doc: ProjectSnapshot, changed: FrameRange, effect: str | None) -> FrameRange:
        renderer = self._renderer
        if renderer is not None and len(changed):
            if effect == "new_motion":  # the dubber or the source moved every curve: rebuild from the cached stages
                self._drop_renderer()
                changed = FrameRange(0, self.timebase.n_frames)
            else:
                whole = effect == "whole_motion"
                motion, (a, b) = update_motion(renderer.motion, doc, self.target_track, self.dubber_track,
                                               target_fps=float(self.timebase.fps),
                                               dubber_fps=float(self.dubber_info.fps) if self.dubber_info
                                               else float(self.timebase.fps),
                                               frames=None if whole else (changed.start, changed.stop))
                renderer.set_motion(motion)
                half = max(int(doc.params.detail_window), 1) // 2
                changed = changed.union(FrameRange(max(a - half, 0), min(b + half, self.timebase.n_frames)))
        self.invalidate(changed)
        return changed

    @property
    def alignment(self) -> SpeechAlignment | None:
        """Words and phones of the dubbed audio on the dub's own clock (None before the analysis).

        Shift them by :meth:`dub_start` to place them on the target timeline.
        """
        return cached_alignment(self.project)

    @property
    def motion(self) -> MotionResult | None:
        """The current motion result (None before the analysis)."""
        r = self.renderer()
        return None if r is None else r.motion

    def motion_view(self) -> MotionView | None:
        """What the editor's views show of the current motion (None before the analysis).

        Builds the renderer on first use: call it off the GUI thread. The
        alignment comes from the stage cache when the motion has none (never
        computed here).
        """
        m = self.motion
        return None if m is None else motion_view(m, None if m.alignment is not None else self.alignment)

    def invalidate(self, frames: FrameRange | None = None) -> None:
        """Forget cached previews in ``frames`` (all when None)."""
        with self._preview_lock:
            self.revision += 1
            if frames is None:
                self._previews.clear()
                return
            for t in [t for t in self._previews if frames.start <= t < frames.stop]:
                del self._previews[t]

    def invalidate_interior(self) -> None:
        """Forget the renderer's teeth model and every preview (the editor chose another teeth frame).

        The teeth proxies are rebuilt on first use from the document's ``teeth_frame``.
        """
        if self._renderer is not None:
            self._renderer.drop_teeth()
        self.invalidate()

    # ------------------------------------------------------------ preview
    def _work(self, doc: ProjectSnapshot | None) -> Project:
        """A private project holding ``doc`` (the document of now when None): what a worker reads."""
        return Project.of(self.project.folder, self.project.snapshot() if doc is None else doc)

    def composite_frame(self, t: int, *, cancel: threading.Event | None = None,
                        doc: ProjectSnapshot | None = None) -> np.ndarray:
        """The result frame ``t`` of the document ``doc`` as the export would write it (cached until an edit touches it).

        Raises
        ------
        Cancelled
            If ``cancel`` is set before the frame is done.
        """
        t = int(np.clip(t, 0, self.timebase.n_frames - 1))
        with self._preview_lock:
            hit = self._previews.get(t)
            if hit is not None:
                self._previews.move_to_end(t)
                return hit
            rev = self.revision
        if cancel is not None and cancel.is_set():
            raise Cancelled()
        frame = self._render(t, self.project.snapshot() if doc is None else doc)
        frame.setflags(write=False)
        with self._preview_lock:
            if rev == self.revision:
                self._previews[t] = frame
                while len(self._previews) > PREVIEW_CACHE_FRAMES:
                    self._previews.popitem(last=False)
        return frame

    def renderer(self, doc: ProjectSnapshot | None = None) -> ShotRenderer | None:
        """The shot renderer, built on first use (from ``doc``) once both faces are captured (else None).

        It takes the results of the last :meth:`analyse` (or
        :meth:`adopt_analysis`) when the project still holds what that motion
        was computed from (the same parameters, curve edits and gains, and the
        analysis's events, for instance once the editor has applied its
        detections); otherwise only their tracks and appearance are kept and the
        motion is computed afresh from the cached stages.
        """
        if not self.analysed:
            return None
        with self._renderer_lock:
            if self._renderer is None:
                work = self._work(doc)
                pending, self._analysed = self._analysed, None
                state = graph.of_tracks(work, self.target_track, self.dubber_track)
                if pending is not None:
                    state = pending[0]
                    if pending[1] != _motion_inputs(work, work.events):
                        state = state.without_motion()
                self._renderer = graph.shot_renderer(work, state)
            return self._renderer

    def _drop_renderer(self) -> None:
        with self._renderer_lock:
            if self._renderer is not None:
                self._renderer.close()
            self._renderer = None
            self._analysed = None

    def _render(self, t: int, doc: ProjectSnapshot) -> np.ndarray:
        rgb = np.array(self.source_frame("target", t), copy=True)
        renderer = self.renderer(doc)
        return rgb if renderer is None else renderer.with_document(doc).render(t, rgb).frame

    # ------------------------------------------------------------ jobs
    def analyse(self, progress: Progress | None = None, *, apply_events: bool = True,
                until: str = "retrieval", doc: ProjectSnapshot | None = None) -> tuple[LipEvent, ...]:
        """Run the analysis stages (cached) and keep their results; returns the detected events.

        The project is not saved. With ``apply_events`` the detections replace
        the automatic events at once (scripts, the command line); the editor
        passes False and applies them as an undoable command on the GUI thread
        (:func:`~vdub_studio.pipeline.motion.merge_with_edits` with the events
        of that moment). ``until`` is the last stage run (at least the
        retrieval; the editor's child process runs on to the appearance, so
        that its results are complete when handed over). With ``doc`` the
        analysis computes from that snapshot (the editor's, taken when it asked)
        and cannot apply its events itself (``apply_events`` must be False).
        """
        if doc is not None and apply_events:
            raise ValueError("an analysis of a snapshot hands its events back; pass apply_events=False")
        work = self.project if doc is None else self._work(doc)
        before = _motion_inputs(work, ())
        state, self.summary = graph.analyse_shot(work, options=graph.RunOptions(apply_events=apply_events),
                                                 until=until, save=False, progress=progress)
        self._keep(state, edited=_motion_inputs(self.project, ()) != before)
        return state.detected

    def _keep(self, state: ShotState, *, edited: bool) -> None:
        """Hold an analysis's results for the renderer (its motion only when nothing was edited meanwhile)."""
        self.target_track, self.dubber_track = state.target_track, state.dubber_track
        self._drop_renderer()
        if edited:
            state = state.without_motion()
        self._analysed = (state, _motion_inputs(self.project, state.events))
        self.invalidate()

    def motion_key(self) -> str:
        """A key of what the motion is computed from now, events aside (taken before an analysis elsewhere)."""
        return _motion_inputs(self.project, ())

    def analysis_handoff(self) -> AnalysisHandoff | None:
        """What this session's last :meth:`analyse` hands to another session (None before one).

        The editor runs the analysis in a child process; the child returns this
        and the editor's session adopts it (:meth:`adopt_analysis`) instead of
        computing anything again.
        """
        pending = self._analysed
        if pending is None:
            return None
        return AnalysisHandoff(pending[0], dict(self.summary))

    def adopt_analysis(self, handoff: AnalysisHandoff, key_before: str,
                       progress: Progress | None = None) -> tuple[LipEvent, ...]:
        """Take the results of an analysis run elsewhere on this project; returns the detected events.

        The tracks, the motion, the appearance and the summary all come from
        ``handoff``; nothing is read back or computed here. The motion is kept
        for the renderer only when this project was not edited meanwhile
        (``key_before``, :meth:`motion_key` taken when that run started);
        otherwise it is computed again from the handed-over tracks (the appearance is kept).
        """
        self.summary = dict(handoff.summary)
        self._keep(handoff.state, edited=self.motion_key() != key_before)
        (progress or null_progress()).update(1.0, message="results taken over")
        return handoff.state.detected

    #: What :meth:`export` can write.
    #: the picture formats (any time: before the analysis they pass the shot through) and the data ones
    VIDEO_FORMATS = ("mp4", "prores", "prores4444", "dnxhr", "png", "png16", "exr", "review")
    EXPORT_FORMATS = VIDEO_FORMATS + ("curves_csv", "livelink_csv")

    def export_formats(self) -> tuple[str, ...]:
        """The export formats available now (the data exports need the analysis)."""
        return self.EXPORT_FORMATS if self.analysed else self.VIDEO_FORMATS

    def export(self, output: str | Path, fmt: str = "mp4", progress: Progress | None = None,
               frame_range: tuple[int, int | None] | None = None, overwrite: bool = True,
               crf: int | None = None, burn_in: bool = False, provenance: bool = True,
               doc: ProjectSnapshot | None = None) -> int:
        """Write the shot (or its curves) to ``output``; return the number of frames written.

        Video is written under a temporary name and renamed when complete.
        ``fmt`` is one of :data:`EXPORT_FORMATS`; ``review`` is the side-by-side
        render (original | dubber | result) as MP4. ``overwrite`` lets an existing
        file be replaced (the editor asks first); an input, a project file or a
        folder with other content is refused whatever it says. ``frame_range``
        limits a video to target frames ``[start, stop)``; ``crf`` sets an MP4's quality;
        ``burn_in`` draws each frame's timecode and frame number (``pipeline.burnin``). Video carries its
        content credentials (:mod:`~vdub_studio.pipeline.provenance`) unless
        ``provenance`` is False (the user asked for an unsigned export). The
        frames are those of the document ``doc`` (see the module's docstring).
        """
        progress = progress or null_progress()
        work = self._work(doc)
        if fmt not in self.EXPORT_FORMATS:
            raise ValueError(f"unknown export format {fmt!r}; known: {', '.join(self.EXPORT_FORMATS)}")
        if fmt in ("curves_csv", "livelink_csv"):
            motion = self.motion
            if motion is None:
                raise VdubError("the curves exist once the shot is analysed: run the analysis first")
            dub.check_output_writable(Path(output), fmt, work, overwrite=overwrite)
            names = self.target_track.blendshape_names
            fps = float(self.timebase.fps)
            if fmt == "curves_csv":
                write_curves_csv(output, motion, fps=fps, names=names)
            else:
                write_livelink_csv(output, motion, self.target_track, fps=fps, names=names)
            progress.update(1.0, message="curves written")
            return self.timebase.n_frames
        video_fmt = "mp4" if fmt == "review" else fmt
        dub.check_output_writable(Path(output), video_fmt, work, overwrite=overwrite)
        renderer = self.renderer(work.snapshot())
        return dub.render_project(work, Path(output), fmt=video_fmt, frame_range=frame_range,
                                  renderer=None if renderer is None else renderer.with_document(work.snapshot()),
                                  passthrough=not self.analysed, review=fmt == "review",
                                  progress=progress, crf=crf, burn_in=burn_in, provenance=provenance)

    def metrics(self, progress: Progress | None = None, *, doc: ProjectSnapshot | None = None) -> dict:
        """Quality figures of the current composite (re-tracked) against the untouched target.

        An audio-driven motion has no dubber mouth to follow: its opening is
        correlated with the stem's loudness instead (``open_corr_loudness``).
        """
        work = self._work(doc)
        renderer = self.renderer(work.snapshot())
        if renderer is None:
            raise VdubError("the metrics need the analysed shot: run the analysis first")
        renderer = renderer.with_document(work.snapshot())
        video = renderer.motion.driving is None and self.dubber_track is not None
        return composite_quality(work, self.target_track, self.dubber_track if video else None,
                                 renderer.motion, renderer, progress=progress,
                                 dubber_fps=float(self.dubber_info.fps) if video else None)

    def save(self) -> None:
        """Save the project."""
        self.project.save()

    def close(self) -> None:
        """Release the open media files."""
        self._drop_renderer()
        with self._reader_lock:
            for r in self._readers.values():
                r.close()
            self._readers.clear()


def _motion_inputs(project: Project, events: tuple[LipEvent, ...] | list[LipEvent]) -> str:
    """What the motion of ``project`` is computed from besides the tracks, with ``events``, as a key."""
    doc = project.snapshot()
    return json.dumps({"params": asdict(doc.params), "overrides": [o.to_dict() for o in doc.curve_overrides],
                       "gains": doc.gain_map() or None,
                       "events": sorted(json.dumps(e.to_dict(), sort_keys=True) for e in events)},
                      sort_keys=True, default=str)
