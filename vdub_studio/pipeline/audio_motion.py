"""The motion stage of an audio-driven project: no dubber video, only the dub stem (docs/audio_driven.md).

These are the pieces the stage graph (:mod:`vdub_studio.pipeline.graph`) runs
in place of the dubber's capture, model and transfer for a project without a
dubber clip (or whose editor chose ``motion_source = "audio"``). The mouth curves come from the actor's own frames, chosen for the
stem's phones (:func:`~vdub_studio.synthesis.audio_drive.drive_from_audio`);
from there on everything is shared with the video-driven path: the curves go
where the transferred dubber curves go
(:func:`~vdub_studio.pipeline.audio_transfer.audio_transfer`: gains,
expressiveness, overrides, range limit), then the lip events are enforced and the detail is retrieved.

Timing: the stem is conformed to the picture, sample 0 at the target's first
frame (or where the two timecodes put it: :func:`~vdub_studio.pipeline.timing.dub_start`);
it is never shifted.

Phones: the actor's shot is labelled from its own audio (forced alignment with
``project.target_script`` when given, phone recognition otherwise); the stem
from the dub's alignment (the dub script, English) or recognition. For a dub in
another language the phones are not used: the acoustic features of the two
recordings choose the frames, and only acoustically confirmed recognised events
are kept (:func:`~vdub_studio.speech.acoustic_events.confirmed_by_acoustics`).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from vdub_studio.core.errors import MediaError, SpeechError
from vdub_studio.core.events import LipEvent
from vdub_studio.core.face_geometry import CLOSED_RATIO, inner_lip_gap
from vdub_studio.core.performance import MOUTH_NAMES, FaceTrack
from vdub_studio.core.progress import Progress
from vdub_studio.core.project import Project
from vdub_studio.media import read_audio
from vdub_studio.pipeline.cache import StageCache, stage_key
from vdub_studio.pipeline.motion import ALIGN_VERSION, AudioMotionInfo, MotionResult, read_alignment, summary, write_alignment
from vdub_studio.speech.acoustic_events import confirmed_by_acoustics
from vdub_studio.speech.align import SpeechAlignment, align_speech
from vdub_studio.speech.events import lip_events, speech_activity
from vdub_studio.synthesis.audio_drive import SILENCE, AudioDrive, drive_from_audio, frame_phones
from vdub_studio.synthesis.mouth_edges import relaxed_rest
from vdub_studio.synthesis.stem_acoustics import acoustic_frames, loudness
from vdub_studio.synthesis.timeline import shift_events

#: Bump when the audio-driven motion changes for the same inputs.
AUDIO_MOTION_VERSION = 5
ANALYSIS_RATE = 16000


def is_audio_driven(project: Project) -> bool:
    """Whether the project's motion comes from the dub audio alone: it has no dubber clip, or the
    editor chose ``motion_source = "audio"`` to compare with the video-driven motion."""
    return project.dubber is None or project.params.motion_source == "audio"


def _target_alignment_file(project: Project):
    key = stage_key("align_target_speech", ALIGN_VERSION, inputs=[project.target.sha256],
                    params={"script": project.target_script or ""})
    return StageCache(project.cache_dir).folder / f"{key}.json"


def target_alignment(project: Project, progress: Progress | None = None) -> tuple[SpeechAlignment | None, str]:
    """Phones of the actor's own dialogue in the target shot (cached), or None when the shot has no speech.

    Returns
    -------
    (SpeechAlignment or None, str)
        The alignment and a sentence for the user when there is none.
    """
    path = _target_alignment_file(project)
    hit = read_alignment(path)
    if hit is not None:
        return hit, ""
    try:
        samples, rate = read_audio(project.target_path(), rate=ANALYSIS_RATE)
        al = align_speech(samples, rate, script=project.target_script, progress=progress)
    except MediaError:
        return None, "the target shot has no audio: every phone takes the fallback viseme shape"
    except SpeechError as exc:
        return None, f"the actor's speech could not be analysed ({exc}): every phone takes the fallback viseme shape"
    write_alignment(path, al)
    return al, ""


def samples_on_frames(path, n: int, fps: float, start_s: float = 0.0) -> tuple[np.ndarray, int]:
    """Mono analysis audio of ``path`` on the target's frames (cut or padded with silence).

    Parameters
    ----------
    path : path
        A media file (no audio track reads as silence).
    n : int
        Target frames to cover, from target time 0.
    fps : float
        The target's frame rate.
    start_s : float
        Where the file's sample 0 sits on the target timeline.

    Returns
    -------
    (ndarray of float32, int)
        ``round(n * rate / fps)`` samples at :data:`ANALYSIS_RATE`, and that rate.
    """
    try:
        x, rate = read_audio(path, rate=ANALYSIS_RATE)
    except MediaError:  # no audio track: silence
        x, rate = np.zeros(0, np.float32), ANALYSIS_RATE
    m = int(round(n * rate / fps))
    k = int(round(start_s * rate))
    out = np.zeros(m, np.float32)
    src = x[max(-k, 0):]
    dst = out[max(k, 0):]
    dst[:min(dst.size, src.size)] = src[:dst.size]
    return out, rate


def audio_events(project: Project, alignment: SpeechAlignment | None, samples: np.ndarray, rate: int,
                 duration: float, start_s: float = 0.0) -> list[LipEvent]:
    """Lip events of the stem on the target timeline.

    ``samples`` are the stem's own (sample 0 = the alignment's time 0), which
    sits at ``start_s`` on the target timeline.

    With an English script they come from the forced alignment (the precise
    source). Otherwise recognised events are kept only where the acoustics
    confirm them.
    """
    if alignment is None:
        return []
    events = lip_events(alignment, samples=samples, rate=rate)
    if not (project.params.english_dub and project.script and alignment.reliable):
        events = confirmed_by_acoustics(events, samples, rate)
    return shift_events(events, start_s, duration=duration)


def reliability(project: Project, dub_alignment: SpeechAlignment | None,
                actor_alignment: SpeechAlignment | None) -> tuple[str, str]:
    """How the audio-driven motion was found: ``(phones, sentence)``.

    ``phones`` is ``"aligned"`` (both recordings force-aligned with their
    scripts), ``"recognised"`` (the actor's phones recognised: less reliable),
    ``"acoustic"`` (no dub script, or a dub in another language: the acoustics
    choose the frames) or ``"fallback"`` (no speech found in the actor's shot).
    """
    if not project.params.english_dub:
        return "acoustic", ("audio-driven from the stem's acoustics (the dub is not in English): opening from "
                            "loudness and spectrum, closures only where a stop or murmur is heard; check the events")
    if actor_alignment is None:
        return "fallback", "audio-driven from the fallback viseme table: the actor's own speech was not found"
    if dub_alignment is None:
        return "acoustic", "audio-driven from the stem's acoustics: its phones could not be analysed"
    if not dub_alignment.reliable:
        return "acoustic", ("audio-driven from the stem's acoustics (no --script: recognised phones are too "
                            "unreliable to choose the frames; closures only where a stop or murmur is heard)")
    if actor_alignment.reliable:
        return "aligned", "audio-driven from aligned phones of the stem and of the actor's shot (scripts given)"
    return "recognised", ("audio-driven from the stem's aligned phones and the actor's recognised ones (less "
                          "reliable; give --target-script for aligned phones)")


def drive(project: Project, target_track: FaceTrack, *, fps: float, dub_alignment: SpeechAlignment | None,
          actor_alignment: SpeechAlignment | None, dub_samples: np.ndarray, rate: int, start_s: float = 0.0,
          **options) -> AudioDrive:
    """The audio-driven mouth weights of the project on the target timeline (:class:`AudioDrive`).

    ``dub_samples`` are on the target's frames (:func:`samples_on_frames`); the dub's
    alignment is on the stem's clock, whose sample 0 is at ``start_s``.
    ``options`` go to :func:`~vdub_studio.synthesis.audio_drive.drive_from_audio` (costs, jaw strength).
    """
    n = target_track.n_frames
    actor_samples, _ = samples_on_frames(project.target_path(), n, fps)
    # recognised dub phones choose worse frames than the acoustics do (bench audio-driven, 512x512 pair:
    # opening correlation 0.15-0.23 with them, 0.30 without): only aligned ones are used
    use_phones = bool(project.params.english_dub and dub_alignment is not None and dub_alignment.reliable
                      and actor_alignment is not None)
    dub_labels = frame_phones(dub_alignment.phones if dub_alignment is not None else (), n, fps, offset_s=start_s)
    actor_labels = frame_phones(actor_alignment.phones if actor_alignment is not None else (), n, fps)
    rest = rest_pose(target_track, actor_labels == SILENCE if actor_alignment is not None else None)
    if not use_phones:
        # acoustics choose the frames; the phones only say where speech is
        times = (np.arange(n) + 0.5) / fps
        dub_speech = speech_activity(dub_samples, rate, times) if dub_samples.any() else np.zeros(n, bool)
        dub_labels = np.where(dub_speech, "X", SILENCE)
        act_speech = speech_activity(actor_samples, rate, times) if actor_samples.any() else np.zeros(n, bool)
        actor_labels = np.where(act_speech, "X", SILENCE)
    return drive_from_audio(
        dub_labels, actor_labels, np.asarray(target_track.blendshapes, dtype=np.float64), fps=fps,
        dub_loudness=loudness(dub_samples, rate, n, fps), actor_loudness=loudness(actor_samples, rate, n, fps),
        actor_valid=np.asarray(target_track.valid), use_phones=use_phones, rest=rest,
        dub_acoustic=acoustic_frames(dub_samples, rate, n, fps),
        actor_acoustic=acoustic_frames(actor_samples, rate, n, fps), **options)


def rest_pose(target_track: FaceTrack, actor_silent: np.ndarray | None) -> np.ndarray:
    """The actor's rest pose for silences: the actor's own relaxed rest where the actor rests with parted
    lips (:func:`~vdub_studio.synthesis.mouth_edges.relaxed_rest` over ``actor_silent``, the silent frames
    of the actor's own phones), else :func:`closed_rest`.

    A speaker who rests with parted lips in the shot keeps them parted in the
    dub's silences too: held still, that is the actor's own stillness, not a
    closed mouth the actor never makes.
    """
    if actor_silent is not None:
        w = np.asarray(target_track.blendshapes, dtype=np.float64)
        valid = np.asarray(target_track.valid, bool)
        gap = np.full(len(w), np.nan)
        gap[valid] = inner_lip_gap(np.asarray(target_track.canonical, dtype=np.float64)[valid])
        cols = [target_track.blendshape_names.index(n) for n in MOUTH_NAMES if n in target_track.blendshape_names]
        k = relaxed_rest(w, gap, np.asarray(actor_silent, bool) & valid, closed_ratio=CLOSED_RATIO, columns=cols)
        if k is not None:
            return w[k].copy()
    return closed_rest(target_track)


def closed_rest(target_track: FaceTrack) -> np.ndarray:
    """The actor's rest pose for silences: the most neutral mouth among the frames with closed lips.

    The most neutral frame overall (least norm of the mouth weights) may have
    parted lips; a parted mouth held still renders and re-tracks less steadily
    than a closed one, and a silent mouth is closed. Frames whose tracked
    inner-lip gap is at most :data:`~vdub_studio.core.face_geometry.CLOSED_RATIO`
    are preferred (the tenth of the frames with the smallest gap when none is).
    """
    w = np.asarray(target_track.blendshapes, dtype=np.float64)
    valid = np.asarray(target_track.valid, bool) & np.isfinite(w).all(axis=1)
    gap = np.full(len(w), np.inf)
    gap[valid] = inner_lip_gap(np.asarray(target_track.canonical, dtype=np.float64)[valid])
    closed = valid & (gap <= CLOSED_RATIO)
    if not closed.any():
        closed = valid & (gap <= np.percentile(gap[valid], 10))
    cols = [target_track.blendshape_names.index(n) for n in MOUTH_NAMES if n in target_track.blendshape_names]
    norms = np.where(closed, np.linalg.norm(np.where(np.isfinite(w), w, 0.0)[:, cols], axis=1), np.inf)
    return w[int(np.argmin(norms))].copy()


def audio_drive_key(project: Project, target_track: FaceTrack, start_s: float) -> str:
    """Cache key of the audio-driven weights (the clips' content, the actor's curves, scripts, language, start)."""
    return stage_key("audio_drive", AUDIO_MOTION_VERSION,
                     inputs=[project.target.sha256, (project.dub_audio or project.dubber).sha256,
                             np.asarray(target_track.blendshapes)],
                     params={"script": project.script or "", "target_script": project.target_script or "",
                             "english": bool(project.params.english_dub), "start": round(float(start_s), 6)})


def driving_weights(project: Project, target_track: FaceTrack, *, fps: float, start_s: float,
                    dub_alignment: SpeechAlignment | None, actor_alignment: SpeechAlignment | None,
                    reliability_words: tuple[str, str], actor_message: str
                    ) -> tuple[np.ndarray, AudioMotionInfo]:
    """The audio-driven mouth weights on the target timeline (cached) and how they were found."""
    cache = StageCache(project.cache_dir)
    key = audio_drive_key(project, target_track, start_s)
    hit = cache.get(key)
    if hit is not None:
        driving, indices, silent = np.asarray(hit["weights"]), np.asarray(hit["indices"]), np.asarray(hit["silent"])
    else:
        dub_samples, rate = samples_on_frames(project.dub_audio_path(), target_track.n_frames, fps, start_s)
        d = drive(project, target_track, fps=fps, dub_alignment=dub_alignment, actor_alignment=actor_alignment,
                  dub_samples=dub_samples, rate=rate, start_s=start_s)
        driving, indices, silent = d.weights, d.selection.indices, d.selection.silent
        cache.put(key, {"weights": driving, "indices": indices, "silent": silent})
    spoken = ~silent.astype(bool)
    info = AudioMotionInfo(
        phones=reliability_words[0], message=reliability_words[1], actor_speech=actor_message,
        moving_frames=int(spoken.sum()),
        fallback_fraction=round(float(np.mean(indices[spoken] < 0)) if spoken.any() else 0.0, 4),
        actor_frames_used=int(np.unique(indices[indices >= 0]).size), still=silent.astype(bool))
    return driving, info


def detect_audio_events(project: Project, alignment: SpeechAlignment | None, duration: float,
                        start_s: float) -> list[LipEvent]:
    """The stem's lip events on the target timeline (:func:`audio_events` on the stem as it is)."""
    stem, stem_rate = read_audio(project.dub_audio_path(), rate=ANALYSIS_RATE)
    return audio_events(project, alignment, stem, stem_rate, duration, start_s)


def audio_summary(motion: MotionResult) -> dict:
    """:func:`~vdub_studio.pipeline.motion.summary` of an audio-driven motion (no dubber figures)."""
    out = summary(replace(motion, dubber_model=motion.target_model))
    for k in ("r2_lips_dubber", "r2_all_dubber", "offset_estimated", "offset_confidence"):
        out.pop(k, None)
    out["dubber_offset_s"] = float(motion.dub_start_s)
    out["motion_source"] = "audio"
    out["audio_phones"] = motion.audio.phones
    out["audio_reliability"] = motion.audio.message
    out["audio_fallback_fraction"] = motion.audio.fallback_fraction
    out["audio_actor_frames_used"] = motion.audio.actor_frames_used
    return out
