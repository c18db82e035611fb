"""The stage graph of one shot: every stage declared once, run by one :func:`run`.

A shot's analysis is a chain of stages (docs/architecture.md, "Stages and
cache"). Each stage is a module-level function
``stage(project, state, options, progress) -> ShotState`` that reads what the
stages before it left in the frozen :class:`ShotState` and returns a copy with
its own result filled in; the cached ones also declare their cache key. The
state holds only picklable values (arrays, frozen dataclasses), so a state can
cross a process boundary (the editor's analysis child) or come back from a Ray
worker, and a stage that has run is never run again for that state.

===================  ==================================================  ===========================
stage                what it leaves in the state                          cached by
===================  ==================================================  ===========================
``capture_target``   the actor's :class:`FaceTrack`                       clip content, face choice
``capture_dubber``   the dubber's track (none without a dubber video)     clip content, face choice
``face_models``      the personalised :class:`FaceModel` of each person   the clip's content
``placement``        where the dubber clip and the dub sit                the match of take and stem
``alignment``        the dub's words and phones (and the actor's)         audio content, script
``transfer``         the curves on the target timeline                    (cheap; the audio drive is)
``events``           the lip events (detected and merged, or the edits)   (cheap)
``enforcement``      the enforced weights and the inner-lip gap           (cheap)
``retrieval``        the retrieved target frame per frame                 features, weights
``appearance``       albedo, lighting and blend weight                    the target track
===================  ==================================================  ===========================

``run(project, until="retrieval")`` stops after the named stage; the command
line, the editor's :class:`~vdub_studio.pipeline.session.Session`, its analysis
child process and a batch worker all call it, each with a
:class:`~vdub_studio.core.progress.Progress` whose share each stage reports in.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from vdub_studio.core.atomic import atomic_write_text
from vdub_studio.core.commands import suppressed_spans
from vdub_studio.core.errors import SpeechError
from vdub_studio.core.events import LipEvent
from vdub_studio.core.performance import FaceTrack
from vdub_studio.core.progress import Progress, null_progress
from vdub_studio.core.project import Project
from vdub_studio.media import probe
from vdub_studio.pipeline import audio_motion, footage, motion, stages, timing
from vdub_studio.pipeline.appearance import ShotRenderer, appearance_stage, kept_frames
from vdub_studio.pipeline.audio_transfer import audio_transfer
from vdub_studio.pipeline.cache import StageCache
from vdub_studio.pipeline.cuts import project_cuts
from vdub_studio.pipeline.motion import AudioMotionInfo, MotionResult
from vdub_studio.render.shot import Appearance
from vdub_studio.speech.align import SpeechAlignment
from vdub_studio.synthesis.enforce import EnforcementResult, enforce_events
from vdub_studio.synthesis.face_model import FaceModel
from vdub_studio.synthesis.retrieval import MouthPCA, RetrievalResult
from vdub_studio.synthesis.transfer import TransferResult


@dataclass(frozen=True)
class RunOptions:
    """What a run does besides computing.

    Attributes
    ----------
    detect : bool
        Detect lip events (from the dub's audio and the dubber's lips); off, the
        project's own events are enforced as they are (a render, an edit).
    apply_events : bool
        With ``detect``: store the merged events in ``project.events``. Off (the
        editor), the project is left alone and ``ShotState.detected`` holds the
        detections, for the editor to merge and apply as one undoable step.
    """

    detect: bool = True
    apply_events: bool = True


@dataclass(frozen=True)
class ShotState:
    """What the stages of one shot have computed so far (picklable; each field is one stage's output).

    Attributes
    ----------
    done : tuple of str
        The stages that have run, in order.
    target_track, dubber_track : FaceTrack or None
        The captures (no dubber track for an audio-driven project without a dubber clip).
    target_fps, dubber_fps : float
        The clips' frame rates (their timelines').
    target_model, dubber_model : FaceModel or None
    offset_s, offset_estimated, offset_confidence, dub_start_s
        The placement (:class:`~vdub_studio.pipeline.motion.MotionResult` says what each means).
    alignment : SpeechAlignment or None
        The dub's words and phones (on the dub's own clock).
    actor_alignment : SpeechAlignment or None
        The actor's own phones (audio-driven projects).
    speech_message : str
    warnings : tuple of str
        Sentences the user must see (why a script was not used, ...).
    transfer : TransferResult or None
    driving : ndarray or None
        Audio-driven projects: the mouth weights chosen from the stem.
    audio : AudioMotionInfo or None
    detected : tuple of LipEvent
        What the events stage detected (empty when it did not detect).
    events : tuple of LipEvent
        The events enforced.
    enforcement : EnforcementResult or None
    retrieval : RetrievalResult or None
    pca : MouthPCA or None
    synth_features : ndarray or None
    appearance : Appearance or None
    mouth_look : LearnedLook or None
        The occlusion test's look of the actor's mouth, learned in the appearance's pass over
        the shot (None when the appearance came from the cache).
    """

    done: tuple[str, ...] = ()
    target_track: FaceTrack | None = None
    dubber_track: FaceTrack | None = None
    target_fps: float = 0.0
    dubber_fps: float = 0.0
    target_model: FaceModel | None = None
    dubber_model: FaceModel | None = None
    offset_s: float = 0.0
    offset_estimated: bool = False
    offset_confidence: float = 0.0
    dub_start_s: float = 0.0
    alignment: SpeechAlignment | None = None
    actor_alignment: SpeechAlignment | None = None
    speech_message: str = ""
    warnings: tuple[str, ...] = ()
    transfer: TransferResult | None = None
    driving: np.ndarray | None = None
    audio: AudioMotionInfo | None = None
    detected: tuple[LipEvent, ...] = ()
    events: tuple[LipEvent, ...] = ()
    enforcement: EnforcementResult | None = None
    retrieval: RetrievalResult | None = None
    pca: MouthPCA | None = None
    synth_features: np.ndarray | None = None
    appearance: Appearance | None = None
    mouth_look: footage.LearnedLook | None = None

    def has(self, stage: str) -> bool:
        """Whether ``stage`` has run for this state."""
        return stage in self.done

    @property
    def motion(self) -> MotionResult | None:
        """The motion the renderer draws (None until the retrieval has run)."""
        if not self.has("retrieval"):
            return None
        return MotionResult(
            self.target_model, self.dubber_model, self.offset_s, self.offset_estimated, self.offset_confidence,
            self.transfer, self.alignment, self.speech_message, list(self.events), self.enforcement,
            self.retrieval, self.pca, np.asarray(self.pca.features), self.detected, self.synth_features,
            self.dub_start_s, self.warnings, self.driving, self.audio)

    @classmethod
    def of_motion(cls, motion_result: MotionResult, target_track: FaceTrack, dubber_track: FaceTrack | None = None,
                  *, target_fps: float, dubber_fps: float = 0.0) -> "ShotState":
        """The state of a shot whose motion was computed already (every stage but the appearance done)."""
        m = motion_result
        return cls(done=MOTION_DONE, target_track=target_track, dubber_track=dubber_track,
                   target_fps=float(target_fps), dubber_fps=float(dubber_fps),
                   target_model=m.target_model, dubber_model=m.dubber_model, offset_s=m.offset_s,
                   offset_estimated=m.offset_estimated, offset_confidence=m.offset_confidence,
                   dub_start_s=m.dub_start_s, alignment=m.alignment, speech_message=m.speech_message,
                   warnings=tuple(m.warnings), transfer=m.transfer, driving=m.driving, audio=m.audio,
                   detected=tuple(m.detected), events=tuple(m.events), enforcement=m.enforcement,
                   retrieval=m.retrieval, pca=m.pca, synth_features=m.synth_features)

    def without_motion(self) -> "ShotState":
        """What stays valid after an edit of the motion's inputs: the captures and the appearance.

        Neither depends on the editor's parameters, curves or events (the face
        models are read again from the cache: which of them a motion needs
        follows the motion source).
        """
        keep = ("capture_target", "capture_dubber", "appearance")
        return ShotState(done=tuple(s for s in self.done if s in keep), target_track=self.target_track,
                         dubber_track=self.dubber_track, target_fps=self.target_fps, dubber_fps=self.dubber_fps,
                         appearance=self.appearance, mouth_look=self.mouth_look)


#: A stage: ``fn(project, state, options, progress) -> state``.
StageFn = Callable[[Project, ShotState, RunOptions, Progress], ShotState]


@dataclass(frozen=True)
class Stage:
    """One stage of the graph: its name, its words for the progress, its function, its share of a run
    and (for a cached stage) its cache key."""

    name: str
    label: str
    fn: StageFn
    weight: float
    key: Callable[[Project, ShotState], str] | None = field(default=None, repr=False)


# --------------------------------------------------------------------------- the stages
def capture_target(project: Project, state: ShotState, options: RunOptions, progress: Progress) -> ShotState:
    """Track the actor's face (:func:`~vdub_studio.pipeline.stages.capture`)."""
    return replace(state, target_track=stages.capture(project, "target", progress=progress),
                   target_fps=float(probe(project.target_path()).fps))


def capture_dubber(project: Project, state: ShotState, options: RunOptions, progress: Progress) -> ShotState:
    """Track the dubber's face; an audio-driven project without a dubber clip has none."""
    if project.dubber is None:
        progress.update(1.0, message="no dubber clip")
        return state
    return replace(state, dubber_track=stages.capture(project, "dubber", progress=progress),
                   dubber_fps=float(probe(project.dubber_path()).fps))


def face_models(project: Project, state: ShotState, options: RunOptions, progress: Progress) -> ShotState:
    """Fit (or read) each person's blendshape model; an audio-driven motion needs the actor's alone."""
    cache = StageCache(project.cache_dir)
    target = motion.cached_model(cache, state.target_track, project.target.sha256, progress.sub(0.0, 0.5, "actor model"))
    dubber = None
    if not audio_motion.is_audio_driven(project):
        dubber = motion.cached_model(cache, state.dubber_track, project.dubber.sha256,
                                     progress.sub(0.5, 1.0, "dubber model"))
    return replace(state, target_model=target, dubber_model=dubber)


def placement(project: Project, state: ShotState, options: RunOptions, progress: Progress) -> ShotState:
    """Place the dubber clip and the dub on the target timeline (:mod:`vdub_studio.pipeline.timing`)."""
    if audio_motion.is_audio_driven(project):   # the stem is conformed to the picture: it is the clock
        start = float(timing.dub_start(project)[0])
        progress.update(1.0, message=f"dub at {start:+.3f} s")
        return replace(state, offset_s=start, offset_estimated=False, offset_confidence=1.0, dub_start_s=start)
    p = timing.placement(project)
    progress.update(1.0, message=f"dubber at {p.dubber_start_s:+.3f} s: {p.how}")
    return replace(state, offset_s=float(p.dubber_start_s), offset_estimated=p.confidence is not None,
                   offset_confidence=float(p.confidence or 0.0), dub_start_s=float(p.dub_start_s))


def alignment(project: Project, state: ShotState, options: RunOptions, progress: Progress) -> ShotState:
    """Align the dub's speech (cached); an audio-driven motion also labels the actor's own phones.

    A video-driven run that does not detect events needs no speech.
    """
    audio = audio_motion.is_audio_driven(project)
    if not (audio or options.detect):
        return state
    message, warnings = "", ()
    try:
        al = motion.dub_alignment(project, progress.sub(0.0, 0.6 if audio else 1.0, "aligning the dub"))
        warnings = tuple(al.warnings)
        if warnings:
            message = warnings[0]
        elif not al.reliable:
            message = "no script: phones were recognised, which is less reliable"
    except SpeechError as exc:
        al, message = None, str(exc)
        rest = "the mouth follows its acoustics only" if audio else "the lip events come from the dubber's lips alone"
        warnings = (f"the dub audio could not be analysed ({exc}): {rest}",)
    actor = None
    if audio:
        actor, actor_message = audio_motion.target_alignment(project, progress.sub(0.6, 1.0, "the actor's phones"))
        if actor_message:
            warnings += (actor_message,)
        state = replace(state, audio=AudioMotionInfo(*audio_motion.reliability(project, al, actor),
                                                     actor_speech=actor_message))
    return replace(state, alignment=al, actor_alignment=actor, speech_message=message, warnings=warnings)


def transfer(project: Project, state: ShotState, options: RunOptions, progress: Progress) -> ShotState:
    """The mouth curves on the target timeline: the dubber's transferred, or the stem's chosen from the actor."""
    fps = state.target_fps
    if audio_motion.is_audio_driven(project):
        info = state.audio
        driving, info = audio_motion.driving_weights(
            project, state.target_track, fps=fps, start_s=state.dub_start_s, dub_alignment=state.alignment,
            actor_alignment=state.actor_alignment, reliability_words=(info.phones, info.message),
            actor_message=info.actor_speech)
        progress.update(1.0, message="audio-driven curves")
        return replace(state, driving=driving, audio=info,
                       transfer=audio_transfer(project.snapshot(), state.target_track, driving, still=info.still))
    tr = motion.transfer_curves(project.snapshot(), state.target_track, state.dubber_track, offset=state.offset_s,
                                target_fps=fps, dubber_fps=state.dubber_fps)
    progress.update(1.0, message="curves transferred")
    return replace(state, transfer=tr)


def events(project: Project, state: ShotState, options: RunOptions, progress: Progress) -> ShotState:
    """The lip events: detected and merged with the editor's (``options.detect``), or the project's own."""
    if not options.detect:
        progress.update(1.0, message=f"{len(project.events)} lip events")
        return replace(state, detected=(), events=tuple(project.events))
    duration = state.target_track.n_frames / state.target_fps
    if audio_motion.is_audio_driven(project):
        detected = audio_motion.detect_audio_events(project, state.alignment, duration, state.dub_start_s)
    else:
        detected = motion.detect_events(project, state.dubber_track, state.alignment, state.offset_s, duration,
                                        dub_start_s=state.dub_start_s)
    merged = motion.merge_with_edits(list(project.events), list(detected), suppressed_spans(project))
    if options.apply_events:
        project.events = merged
    progress.update(1.0, message=f"{len(merged)} lip events")
    return replace(state, detected=tuple(detected), events=tuple(merged))


def enforcement(project: Project, state: ShotState, options: RunOptions, progress: Progress) -> ShotState:
    """Close the mouth in every closure event (:func:`~vdub_studio.synthesis.enforce.enforce_events`)."""
    enf = enforce_events(state.target_model, state.transfer.final, list(state.events), fps=state.target_fps,
                         window_frames=project.params.closure_window, progress=progress)
    return replace(state, enforcement=enf)


def retrieval(project: Project, state: ShotState, options: RunOptions, progress: Progress) -> ShotState:
    """Retrieve a target frame per frame for the detail (:func:`~vdub_studio.pipeline.motion.retrieve`)."""
    partial = MotionResult(state.target_model, state.dubber_model, state.offset_s, state.offset_estimated,
                           state.offset_confidence, state.transfer, state.alignment, state.speech_message,
                           list(state.events), state.enforcement, None)
    res, pca, synth = motion.retrieve(StageCache(project.cache_dir), state.target_track, partial, project.params,
                                      progress)
    return replace(state, retrieval=res, pca=pca, synth_features=np.asarray(synth))


def appearance(project: Project, state: ShotState, options: RunOptions, progress: Progress) -> ShotState:
    """Estimate the actor's albedo and lighting for the renderer (cached by the target's capture).

    The same pass over the shot learns the occlusion test's look of the actor's mouth
    (:class:`~vdub_studio.pipeline.footage.LookLearner`), which :func:`shot_renderer` hands on.
    """
    from vdub_studio.capture import canonical_mesh
    from vdub_studio.pipeline.appearance import lower_face_weight
    from vdub_studio.render.texture import TextureSpace

    key = stages.capture_key(project, "target")
    mesh = canonical_mesh()
    ts = TextureSpace.build(mesh.uv, mesh.triangles, size=APPEARANCE_TEXTURE)
    learner = footage.LookLearner(state.target_track, ts, lower_face_weight(state.target_model, mesh.vertices),
                                  track_key=key)
    app = appearance_stage(project, state.target_track, state.target_model, track_key=key, progress=progress,
                           also=learner)
    return replace(state, appearance=app, mouth_look=learner.learned())


#: Side of the appearance's texture (the estimate's default); the occlusion learner unwraps at it too.
APPEARANCE_TEXTURE = 256

#: Every stage, in the order a run takes them.
STAGES: tuple[Stage, ...] = (
    Stage("capture_target", "tracking the actor", capture_target, 35.0,
          key=lambda project, _state: stages.capture_key(project, "target")),
    Stage("capture_dubber", "tracking the dubber", capture_dubber, 35.0,
          key=lambda project, _state: stages.capture_key(project, "dubber")),
    Stage("face_models", "face models", face_models, 6.0,
          key=lambda project, _state: motion.model_key(project.target.sha256)),
    Stage("placement", "placing the dubber", placement, 1.5),
    Stage("alignment", "aligning the dub", alignment, 6.0, key=lambda project, _state: motion.alignment_key(project)),
    Stage("transfer", "transferring the curves", transfer, 1.5),
    Stage("events", "lip events", events, 1.5),
    Stage("enforcement", "enforcing closures", enforcement, 4.5),
    Stage("retrieval", "retrieving target frames", retrieval, 9.0),
    Stage("appearance", "estimating the appearance", appearance, 30.0),
)
STAGE_NAMES: tuple[str, ...] = tuple(s.name for s in STAGES)
#: The stages a motion result stands for.
MOTION_DONE: tuple[str, ...] = STAGE_NAMES[:STAGE_NAMES.index("retrieval") + 1]


def run(project: Project, *, until: str = "retrieval", state: ShotState | None = None,
        options: RunOptions = RunOptions(), progress: Progress | None = None) -> ShotState:
    """Run the shot's stages up to and including ``until``, skipping those ``state`` already holds.

    Parameters
    ----------
    project : Project
        Supplies the media, the parameters and the editor's edits.
    until : str
        The last stage to run (one of :data:`STAGE_NAMES`).
    state : ShotState, optional
        What has been computed already (nothing by default).
    options : RunOptions
    progress : Progress, optional
        Each stage reports into its share (by :attr:`Stage.weight`), labelled with its :attr:`Stage.label`.

    Returns
    -------
    ShotState

    Raises
    ------
    ValueError
        If ``until`` is not a stage.

    Examples
    --------
    >>> run(None, until="nothing")
    Traceback (most recent call last):
    ...
    ValueError: until must be one of capture_target, capture_dubber, face_models, placement, alignment, \
transfer, events, enforcement, retrieval, appearance; got 'nothing'
    """
    if until not in STAGE_NAMES:
        raise ValueError(f"until must be one of {', '.join(STAGE_NAMES)}; got {until!r}")
    state = state or ShotState()
    progress = progress or null_progress()
    todo = [s for s in STAGES[:STAGE_NAMES.index(until) + 1] if not state.has(s.name)]
    total = sum(s.weight for s in todo) or 1.0
    at = 0.0
    for s in todo:
        sub = progress.sub(at / total, (at + s.weight) / total, s.label)
        state = replace(s.fn(project, state, options, sub), done=state.done + (s.name,))
        at += s.weight
    progress.update(1.0)
    return state


def stage(name: str) -> Stage:
    """The declared stage called ``name``."""
    return STAGES[STAGE_NAMES.index(name)]


def shot_renderer(project: Project, state: ShotState, *, progress: Progress | None = None,
                  **options) -> ShotRenderer:
    """A :class:`~vdub_studio.pipeline.appearance.ShotRenderer` of the shot (what is missing is run first).

    Missing motion is computed from the project's events, without detecting new ones;
    ``options`` go to the renderer (``cache_bytes``).
    """
    progress = progress or null_progress()
    state = run(project, until="appearance", state=state, options=RunOptions(detect=False),
                progress=progress.sub(0.0, 0.9))
    target, app = state.target_track, state.appearance
    occlusion = footage.occlusion_stage(project, target, app, track_key=stages.capture_key(project, "target"),
                                        progress=progress.sub(0.9, 1.0, "occlusion"), learned=state.mouth_look)
    shot_footage = footage.ShotFootage(target, occlusion, app,
                                       disturbed=footage.disturbed_frames(target, state.motion.target_model))
    options.setdefault("kept", kept_frames(project, app, track_key=stages.capture_key(project, "target")))
    return ShotRenderer(project.snapshot(), target, state.motion, app, target=project.target_path(),
                        footage=shot_footage, **options)


def analysis_summary(project: Project, state: ShotState) -> dict:
    """JSON-ready figures of an analysis (``vdub-studio info``, the editor's pre-flight)."""
    m = state.motion
    cuts = {"target_cuts": project_cuts(project, "target")}
    if audio_motion.is_audio_driven(project):
        return {**audio_motion.audio_summary(m), **cuts}
    return {**motion.summary(m), **timing.placement_summary(project), **timing.suggestion_summary(project), **cuts}


def of_tracks(project: Project, target_track: FaceTrack | None, dubber_track: FaceTrack | None = None) -> ShotState:
    """The state of a shot whose faces were captured already (the given tracks count as captured)."""
    state = ShotState()
    if target_track is not None:
        state = replace(state, done=("capture_target",), target_track=target_track,
                        target_fps=float(probe(project.target_path()).fps))
    if dubber_track is not None or (target_track is not None and project.dubber is None):
        state = replace(state, done=state.done + ("capture_dubber",), dubber_track=dubber_track,
                        dubber_fps=float(probe(project.dubber_path()).fps) if dubber_track is not None else 0.0)
    return state


#: Where the last analysis's summary is kept (in the project's disposable cache, not in the document).
SUMMARY_FILE = "analysis_summary.json"


def stored_summary(project: Project) -> dict:
    """The summary of the project's last analysis (``{}`` before one).

    Read from the cache; a project saved before the summary left the document
    (schema 2) still has it there (``Project.legacy``), read then.
    """
    path = project.cache_dir / SUMMARY_FILE
    try:
        return dict(json.loads(path.read_text()))
    except (OSError, ValueError, TypeError):
        return dict(project.legacy.get("analysis") or {})


def store_summary(project: Project, summary: dict) -> None:
    """Keep ``summary`` as the project's last analysis (atomically; a cache that cannot be written keeps none)."""
    try:
        project.cache_dir.mkdir(parents=True, exist_ok=True)
        atomic_write_text(project.cache_dir / SUMMARY_FILE, json.dumps(summary, default=str))
    except OSError:
        pass


def analyse_shot(project: Project, *, state: ShotState | None = None, options: RunOptions = RunOptions(),
                 until: str = "retrieval", save: bool = True,
                 progress: Progress | None = None) -> tuple[ShotState, dict]:
    """Run the analysis (to ``until``, at least the motion); return its results and their summary.

    The summary (:func:`analysis_summary`) is kept beside the results, in the
    cache (:func:`stored_summary` reads it for ``vdub-studio info``). With ``save`` the project is saved (its
    events, when ``options.apply_events``). The editor passes ``save=False`` and
    ``RunOptions(apply_events=False)``: it applies the detections as one
    undoable step and saves when the user says so.
    """
    if STAGE_NAMES.index(until) < STAGE_NAMES.index("retrieval"):
        raise ValueError(f"an analysis runs at least to the retrieval; got until={until!r}")
    state = run(project, until=until, state=state, options=options, progress=progress)
    summary = analysis_summary(project, state)
    store_summary(project, summary)
    if save:
        project.save()
    return state, summary
