"""The motion half of the method over a project: the pieces of the motion stages.

The stages themselves (face models, placement, alignment, transfer, events,
enforcement, retrieval) are declared once in :mod:`vdub_studio.pipeline.graph`;
this module holds their video-driven pieces and the result they add up to,
:class:`MotionResult` (docs/method.md sections 2-5), and the local update after
an edit (:func:`update_motion`). The slow pieces (face models, speech
alignment, retrieval) are cached by content; the rest is recomputed in well
under a second.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from vdub_studio.capture.canonical import canonical_mesh
from vdub_studio.core.atomic import atomic_write_text
from vdub_studio.core.events import EventKind, EventStatus, LipEvent
from vdub_studio.core.performance import MOUTH_NAMES, FaceTrack
from vdub_studio.core.progress import Progress
from vdub_studio.core.project import MethodParams, Project, ProjectSnapshot
from vdub_studio.media import read_audio
from vdub_studio.pipeline.audio_transfer import audio_transfer
from vdub_studio.pipeline.cache import StageCache, stage_key
from vdub_studio.speech.align import Segment, SpeechAlignment, align_speech
from vdub_studio.speech.events import (drop_open_mouth_labiodentals, lip_events, lip_events_from_track,
                                       merge_event_sources)
from vdub_studio.synthesis.enforce import EnforcementResult, enforce_events
from vdub_studio.synthesis.face_model import FaceModel, fit_face_model, synthesise_geometry
from vdub_studio.synthesis.retrieval import MouthPCA, RetrievalResult
from vdub_studio.synthesis.retrieval.energy import make_result
from vdub_studio.synthesis.retrieval.exact import resolve_window
from vdub_studio.synthesis.retrieval.windowed import solve_windowed
from vdub_studio.synthesis.retrieval.features import mouth_features, mouth_region_indices
from vdub_studio.synthesis.timeline import map_to_target, shift_events
from vdub_studio.synthesis.transfer import (TransferResult, limit_to_actor_range,
                                            transfer_weights)

MODEL_VERSION = 2
ALIGN_VERSION = 3
RETRIEVAL_VERSION = 1


@dataclass(frozen=True)
class AudioMotionInfo:
    """How an audio-driven motion was found (:mod:`vdub_studio.pipeline.audio_motion`).

    Attributes
    ----------
    phones : str
        ``"aligned"``, ``"recognised"``, ``"acoustic"`` or ``"fallback"``
        (:func:`~vdub_studio.pipeline.audio_motion.reliability`).
    message : str
        The same in a sentence for the user.
    actor_speech : str
        Why the actor's own phones are missing ("" when they are there).
    moving_frames : int
        Frames where the stem speaks.
    fallback_fraction : float
        Share of the speaking frames that took the fallback viseme shape.
    actor_frames_used : int
        Distinct actor frames the unit selection chose.
    still : ndarray of bool, shape (f,)
        The stem's silent frames (the mouth is held at rest there).
    """

    phones: str
    message: str
    actor_speech: str = ""
    moving_frames: int = 0
    fallback_fraction: float = 0.0
    actor_frames_used: int = 0
    still: np.ndarray | None = None


@dataclass(frozen=True)
class MotionResult:
    """Everything the motion stages computed for a project.

    Attributes
    ----------
    target_model, dubber_model : FaceModel
        The personalised blendshape models (with their held-out R^2); no
        ``dubber_model`` (None) for an audio-driven motion.
    offset_s : float
        Where the dubber clip starts on the target timeline (seconds; see
        :mod:`vdub_studio.pipeline.timing`).
    offset_estimated : bool
        Whether ``offset_s`` was measured (the take's audio found in the dub
        stem), rather than set by the editor or the default 0.
    offset_confidence : float
        The measure's normalised correlation (0 when nothing was measured).
    transfer : TransferResult
        The dubber's raw, corrected and final curves on the target timeline.
    alignment : SpeechAlignment or None
        Words and phones of the dubbed audio (on the dubber's clock), or None when
        the speech analysis could not run (``speech_message`` says why).
    speech_message : str
    events : list of LipEvent
        The events on the target timeline that were enforced.
    enforcement : EnforcementResult
        Final weights, corrective displacements and the measured inner-lip gap.
    retrieval : RetrievalResult
        Retrieved target frame per target frame, ``i(t)``, and its energy terms.
    detected : tuple of LipEvent
        The automatic events this run detected (empty when it did not detect).
    synth_features : ndarray, shape (f, k), optional
        Retrieval features of the synthesised mouth per frame (so that a local
        update recomputes only the frames an edit changed).
    dub_start_s : float
        Where the dub's sample 0 sits on the target timeline (its words, phones
        and silences are placed by it; a stem is never moved).
    warnings : tuple of str
        Sentences the user must see: why a script given was not used, or why the
        dub audio could not be analysed, and where the lip events came from instead.
    """

    target_model: FaceModel
    dubber_model: FaceModel | None
    offset_s: float
    offset_estimated: bool
    offset_confidence: float
    transfer: TransferResult
    alignment: SpeechAlignment | None
    speech_message: str
    events: list[LipEvent]
    enforcement: EnforcementResult
    retrieval: RetrievalResult | None
    pca: MouthPCA | None = None
    target_features: np.ndarray | None = None
    detected: tuple[LipEvent, ...] = ()
    synth_features: np.ndarray | None = None
    dub_start_s: float = 0.0
    warnings: tuple[str, ...] = ()
    #: audio-driven projects (:mod:`vdub_studio.pipeline.audio_motion`): the mouth weights
    #: chosen from the stem, used where the dubber's curves go, and how reliable they are
    driving: np.ndarray | None = None
    audio: AudioMotionInfo | None = None

    @property
    def final_weights(self) -> np.ndarray:
        """Weights after enforcement, shape (f, 52)."""
        return self.enforcement.beta

    def synthesised_geometry(self, frames: slice | None = None) -> np.ndarray:
        """The actor's synthesised canonical mesh per frame (all, or ``frames``), shape (f, 468, 3)."""
        sel = slice(None) if frames is None else frames
        enf = self.enforcement
        geo = synthesise_geometry(self.target_model, enf.beta[sel])
        if enf.corrective_shape is not None:
            geo = geo + enf.corrective_amount[sel][:, None, None] * enf.corrective_shape[None]
        return geo


def model_key(key_input: str) -> str:
    """Cache key of the face model fitted to the track of the clip with content hash ``key_input``."""
    return stage_key("fit_face_model", MODEL_VERSION, inputs=[key_input])


def cached_model(cache: StageCache, track: FaceTrack, key_input: str, progress: Progress) -> FaceModel:
    """The personalised face model of ``track`` (fitted once per clip content, then read from ``cache``)."""
    key = model_key(key_input)
    path = cache.path(key)
    if path.is_file():
        try:
            return FaceModel.load(path)
        except (OSError, ValueError, KeyError):
            path.unlink(missing_ok=True)
    model = fit_face_model(track, progress=progress)
    try:  # the cache is disposable: a read-only or full disk leaves the model uncached
        cache.folder.mkdir(parents=True, exist_ok=True)
        model.save(path)
    except OSError:
        pass
    return model


def _alignment_script(project: Project) -> str | None:
    """The script the English acoustic model can align: none for a dub in another language."""
    return project.script if project.params.english_dub else None


def alignment_key(project: Project) -> str:
    """Cache key of the speech alignment of the project's dubbed audio."""
    ref = project.dub_audio or project.dubber
    return stage_key("align_speech", ALIGN_VERSION, inputs=[ref.sha256],
                     params={"script": _alignment_script(project)})   # "" (an empty script) is not None


def _alignment_file(project: Project) -> Path:
    return StageCache(project.cache_dir).folder / f"{alignment_key(project)}.json"


def read_alignment(path: Path) -> SpeechAlignment | None:
    """A :class:`SpeechAlignment` stored by :func:`write_alignment`, or None (a damaged file is removed)."""
    if not path.is_file():
        return None
    try:
        d = json.loads(path.read_text())
        return SpeechAlignment(
            words=tuple(Segment(*w) for w in d["words"]), phones=tuple(Segment(*p) for p in d["phones"]),
            source=d["source"], reliable=d["reliable"], unknown_words=tuple(map(tuple, d["unknown_words"])),
            duration=d["duration"], refined=d["refined"], phone_word=tuple(d["phone_word"]),
            fit=d["fit"], warnings=tuple(d["warnings"]))
    except (OSError, ValueError, KeyError, TypeError):
        path.unlink(missing_ok=True)
        return None


def write_alignment(path: Path, al: SpeechAlignment) -> None:
    """Store a :class:`SpeechAlignment` as JSON (atomically)."""
    atomic_write_text(path, json.dumps({
        "words": [[s.start, s.end, s.label] for s in al.words],
        "phones": [[s.start, s.end, s.label] for s in al.phones],
        "source": al.source, "reliable": al.reliable, "unknown_words": [list(u) for u in al.unknown_words],
        "duration": al.duration, "refined": al.refined, "phone_word": list(al.phone_word),
        "fit": al.fit, "warnings": list(al.warnings)}))


def cached_alignment(project: Project) -> SpeechAlignment | None:
    """The stored alignment of the project's dubbed audio (on the dub's clock), or None; never computes."""
    return read_alignment(_alignment_file(project))


def dub_alignment(project: Project, progress: Progress | None = None) -> SpeechAlignment:
    """Speech alignment of the dubbed audio, cached by audio content and script.

    Raises
    ------
    SpeechError
        If the dub audio cannot be analysed.
    """
    hit = cached_alignment(project)
    if hit is not None:
        return hit
    samples, rate = read_audio(project.dub_audio_path(), rate=16000)
    al = align_speech(samples, rate, script=_alignment_script(project), fallback=True, progress=progress)
    try:  # the cache is disposable: a read-only or full disk leaves the alignment uncached
        write_alignment(_alignment_file(project), al)
    except OSError:
        pass
    return al


def detect_events(project: Project, dubber_track: FaceTrack, alignment: SpeechAlignment | None, offset_s: float,
                  duration: float, *, dub_start_s: float | None = None) -> list[LipEvent]:
    """Automatic lip events on the target timeline from the audio and the dubber's lips.

    ``offset_s`` places the dubber clip, ``dub_start_s`` (default: the same) the
    dub audio: events found in the audio are brought onto the dubber's clock
    before the two sources are merged.
    """
    samples, rate = read_audio(project.dub_audio_path(), rate=16000)
    audio_events = lip_events(alignment, samples=samples, rate=rate) if alignment is not None else []
    if dub_start_s is not None and dub_start_s != offset_s:
        audio_events = shift_events(audio_events, dub_start_s - offset_s)
    visual = lip_events_from_track(dubber_track, samples=samples if project.dub_audio is None else None,
                                   rate=rate if project.dub_audio is None else None)
    # a script that was given but not used (alignment.warnings says why) counts as none
    english = bool(project.params.english_dub and alignment is not None and alignment.source == "alignment")
    if not english:   # recognised phones are less reliable: the dubber's lips may overrule an /f v/
        audio_events = drop_open_mouth_labiodentals(audio_events, dubber_track)
    merged = merge_event_sources(audio_events, visual, language_is_english=english) if audio_events else visual
    return shift_events(merged, offset_s, duration=duration)


def merge_with_edits(existing: list[LipEvent], automatic: list[LipEvent],
                     suppressed: list[tuple[float, float]] = ()) -> list[LipEvent]:
    """Keep the editor's edited and verified events; add automatic ones that do not overlap them.

    Automatic events that overlap a ``suppressed`` span (where the editor
    deleted a detected event) are not added again.

    Examples
    --------
    >>> from vdub_studio.core.events import LipEvent, EventStatus
    >>> kept = LipEvent(1.0, 1.2, status=EventStatus.VERIFIED)
    >>> auto = [LipEvent(1.1, 1.3), LipEvent(2.0, 2.1), LipEvent(3.0, 3.1)]
    >>> [(e.start, e.status.value) for e in merge_with_edits([kept, LipEvent(5, 6)], auto, [(2.05, 2.2)])]
    [(1.0, 'verified'), (3.0, 'automatic')]
    """
    kept = [e for e in existing if e.status != EventStatus.AUTOMATIC or e.kind == EventKind.MIX]
    # an unchanged detection keeps its event (and id): a re-analysis that finds
    # the same closures changes nothing the editor has selected or scripted
    previous = {(e.start, e.end, e.kind, e.source): e for e in existing if e not in kept}
    out = list(kept)
    for e in automatic:
        if any(e.start < b and a < e.end for a, b in suppressed):
            continue
        if not any(e.start < k.end and k.start < e.end for k in kept if k.kind != EventKind.MIX):
            out.append(previous.get((e.start, e.end, e.kind, e.source), e))
    return sorted(out, key=lambda e: (e.start, e.end))


#: Synthesised frames whose meshes exist at once while their mouth features are computed: a
#: 10-minute shot's meshes would be 170 MB of float64 (``docs/benchmarks.md``, "Long shots").
FEATURE_CHUNK = 2048


def synthesised_mouth_features(motion_result: "MotionResult", pca: MouthPCA, frames: slice | None = None,
                               *, chunk: int = FEATURE_CHUNK) -> np.ndarray:
    """Mouth features of the synthesised meshes (all frames, or ``frames``), ``chunk`` meshes at a time.

    Each frame's features depend on its own mesh only, so the result is the same
    as projecting all meshes at once; only ``chunk`` of them are held.
    """
    f = int(motion_result.enforcement.beta.shape[0])
    a, b, _ = (frames or slice(None)).indices(f)
    idx = mouth_region_indices(canonical_mesh().vertices)
    parts = [mouth_features(motion_result.synthesised_geometry(slice(s, min(b, s + chunk)))[:, idx],
                            basis=pca).features for s in range(a, b, chunk)]
    if not parts:
        return np.zeros((0, pca.n_components))
    return parts[0] if len(parts) == 1 else np.concatenate(parts)


def retrieve(cache: StageCache, target_track: FaceTrack, synthesised: "MotionResult", params: MethodParams,
             progress: Progress) -> tuple[RetrievalResult, MouthPCA, np.ndarray]:
    """The space-time retrieval of target frames for the synthesised mouth (cached by features and weights).

    Exact up to :data:`~vdub_studio.synthesis.retrieval.windowed.WINDOW_FRAMES` synthesised
    frames, the windowed solver with its proven gap above (``docs/retrieval.md``, "Long shots").
    Returns the result, the target's mouth PCA and the synthesised frames' features.
    """
    idx = mouth_region_indices(canonical_mesh().vertices)
    target_geo = np.asarray(target_track.canonical[:, idx], dtype=np.float64)
    valid = np.asarray(target_track.valid)
    if not valid.all():
        # invalid frames are never candidates: give them the nearest valid frame's geometry
        good = np.flatnonzero(valid)
        near = good[np.clip(np.searchsorted(good, np.arange(len(valid))), 0, len(good) - 1)]
        target_geo = target_geo[near]
    pca = mouth_features(target_geo)
    del target_geo
    synth = synthesised_mouth_features(synthesised, pca)
    w = (float(params.w_b), float(params.w_m), float(params.w_f))
    key = stage_key("retrieve_frames", RETRIEVAL_VERSION, inputs=[pca.features, synth], params=w)
    hit = cache.get(key)
    if hit is not None:
        # an entry without a lower bound is the exact solver's
        lower = float(hit["lower_bound"]) if "lower_bound" in hit else None
        res = make_result(pca.features, synth, np.asarray(hit["indices"]), w, seconds=0.0,
                          method="exact" if lower is None else "windowed",
                          certificate="global-optimum" if lower is None else "lower-bound", gap=0.0,
                          lower_bound=lower)
        if lower is not None:
            res = replace(res, gap=max(0.0, (res.energy - lower) / res.energy) if res.energy > 0 else 0.0)
        return res, pca, synth
    res: RetrievalResult = solve_windowed(pca.features, synth, w_b=w[0], w_m=w[1], w_f=w[2],
                                          progress=progress)
    entry = {"indices": np.asarray(res.indices)}
    if res.lower_bound is not None:
        entry["lower_bound"] = np.float64(res.lower_bound)
    cache.put(key, entry)
    return res, pca, synth


def summary(motion: MotionResult) -> dict:
    """JSON-ready figures of a motion result, kept in the project for ``vdub-studio info``."""
    counts: dict[str, int] = {}
    for e in motion.events:
        counts[e.kind.value] = counts.get(e.kind.value, 0) + 1
    enf = motion.enforcement
    inside = np.asarray(enf.enforced, dtype=bool) & np.array([k == "bilabial" for k in enf.kind], dtype=bool)
    r = motion.retrieval
    idx = np.asarray(r.indices)
    return {
        "r2_lips_target": round(float(motion.target_model.r2_lips), 4),
        "r2_lips_dubber": round(float(motion.dubber_model.r2_lips), 4),
        "r2_all_target": round(float(motion.target_model.r2_all), 4),
        "r2_all_dubber": round(float(motion.dubber_model.r2_all), 4),
        "dubber_offset_s": round(motion.offset_s, 6),
        "dub_start_s": round(motion.dub_start_s, 6),
        "offset_measured": motion.offset_estimated,
        "placement_confidence": round(motion.offset_confidence, 3),
        "speech_source": "none" if motion.alignment is None else motion.alignment.source,
        "speech_message": motion.speech_message,
        "warnings": list(motion.warnings),
        "events_by_kind": counts,
        "enforced_frames": int(np.asarray(enf.enforced, dtype=bool).sum()),
        "closure_frames": int(inside.sum()),
        "max_gap_in_closures": round(float(np.max(np.asarray(enf.gap)[inside], initial=0.0)), 4),
        "retrieval_energy": round(float(r.energy), 3),
        "retrieval_certificate": r.certificate,
        "retrieval_repeat_fraction": round(float(np.mean(idx[1:] == idx[:-1])) if idx.size > 1 else 0.0, 4),
    }


def transfer_curves(doc: ProjectSnapshot, target_track: FaceTrack, dubber_track: FaceTrack, *, offset: float,
                    target_fps: float, dubber_fps: float) -> TransferResult:
    """The dubber's curves on the target timeline through the editor's controls (docs/method.md section 3)."""
    p = doc.params
    mapped, coverage = map_to_target(np.asarray(dubber_track.blendshapes), dubber_fps=dubber_fps,
                                     target_fps=target_fps, n_target=target_track.n_frames, offset_s=offset,
                                     policy=p.length_policy, dubber_valid=np.asarray(dubber_track.valid))
    overrides = list(doc.curve_overrides)
    actor = np.asarray(target_track.blendshapes)
    names = target_track.blendshape_names
    if p.extrapolation > 0:
        # limit the dubber's curves before overrides, so that an editor's key is taken as given
        cols = [names.index(n) for n in MOUTH_NAMES if n in names]
        mapped = limit_to_actor_range(mapped, actor, columns=cols, factor=p.extrapolation,
                                      actor_valid=np.asarray(target_track.valid))
    return transfer_weights(actor, mapped, names=names,
                            expressiveness=p.expressiveness, gains=doc.gain_map() or None,
                            match_distribution=p.match_distribution, overrides=overrides,
                            coverage=coverage, actor_valid=np.asarray(target_track.valid))


def update_motion(previous: MotionResult, doc: ProjectSnapshot, target_track: FaceTrack, dubber_track: FaceTrack, *,
                  target_fps: float, dubber_fps: float, frames: tuple[int, int] | None = None) -> tuple[MotionResult, tuple[int, int]]:
    """Bring a motion result up to date after an edit (``doc``: the project's choices after it).

    The curves are transferred again (cheap), the closures are re-enforced only
    in ``frames`` (with their ramps), and the retrieval is re-solved only in a
    window around them with its ends held (:func:`~vdub_studio.synthesis.retrieval.exact.resolve_window`).
    With ``frames=None`` everything is recomputed from the cached models.

    Returns
    -------
    motion : MotionResult
    changed : (int, int)
        The target frames whose result may differ (the retrieval window included).
    """
    p = doc.params
    n = target_track.n_frames
    if previous.driving is not None:  # audio-driven: the stem's curves stand where the dubber's go
        still = None if previous.audio is None else previous.audio.still
        transfer = audio_transfer(doc, target_track, previous.driving, still=still)
    else:
        transfer = transfer_curves(doc, target_track, dubber_track, offset=previous.offset_s, target_fps=target_fps,
                             dubber_fps=dubber_fps)
    events = list(doc.events)
    a, b = (0, n) if frames is None else (max(int(frames[0]), 0), min(int(frames[1]), n))
    if b <= a:
        return previous, (a, a)
    window = enforce_events(previous.target_model, transfer.final[a:b], events, fps=target_fps,
                            window_frames=p.closure_window, first_frame=a)
    old = previous.enforcement

    def splice(full, part):
        out = np.array(full, copy=True)
        out[a:b] = part
        return out

    kind = list(old.kind)
    kind[a:b] = list(window.kind)
    enforcement = replace(old, beta=splice(old.beta, window.beta), gap=splice(old.gap, window.gap),
                          enforced=splice(old.enforced, window.enforced), kind=tuple(kind),
                          weight=splice(old.weight, window.weight),
                          corrective_shape=old.corrective_shape if old.corrective_shape is not None
                          else window.corrective_shape,
                          corrective_amount=splice(old.corrective_amount, window.corrective_amount))
    partial = replace(previous, transfer=transfer, events=events, enforcement=enforcement)
    if frames is not None and previous.synth_features is not None:
        # outside [a, b) the weights are the old ones, so are the features: project only the edit
        synth = np.array(previous.synth_features, copy=True)
        synth[a:b] = synthesised_mouth_features(partial, previous.pca, slice(a, b))
    else:
        synth = synthesised_mouth_features(partial, previous.pca)
    w = dict(w_b=float(p.w_b), w_m=float(p.w_m), w_f=float(p.w_f))
    prev_w = tuple(previous.retrieval.weights)
    if frames is None or tuple(w.values()) != prev_w:
        retrieval = solve_windowed(previous.target_features, synth, **w)
        ra, rb = 0, n
    else:
        retrieval = resolve_window(previous.target_features, synth, previous.retrieval, a, b)
        ra, rb = retrieval.window
    return replace(partial, retrieval=retrieval, synth_features=np.asarray(synth)), (min(a, ra), max(b, rb))
