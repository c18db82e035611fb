"""Benchmark ``motion``: personalised face models, closure enforcement and dubber offset on the real clips.

Per clip (tracked with :func:`~vdub_studio.capture.track_clip`):

- ``r2_lips`` / ``r2_all``: held-out R^2 of the lip landmarks / all landmarks of
  :func:`~vdub_studio.synthesis.face_model.fit_face_model` with its defaults
  (10 contiguous temporal folds);
- ``r2_lips_guard2``: the same with a guard band of 2 frames each side of every
  test block left out of training (a stricter hold-out);
- ``closure_rate``: fraction of frames inside synthetic closure intervals (4
  frames around the clip's most open, well-separated frames; 3 per clip) whose
  enforced mesh has an inner-lip gap of at most 2 % of the mouth width;
  ``open_gap_before`` is the mean gap there before enforcement;
- ``corrective``: whether the closure corrective was needed;
- ``offset_error_ms``: error of :func:`~vdub_studio.synthesis.timeline.estimate_offset`
  on the clip's own audio shifted by +0.24 s and -0.36 s (the larger of the two),
  with ``offset_confidence_min``.

Summaries: ``r2_lips_min``, ``r2_lips_median``, ``closure_rate_min``,
``offset_error_ms_max``, and for the GRID dub pair ``dub_offset_s`` (actor
``grid_bbaf2n``, dubber ``grid_pwij3p``: different sentences, so no ground
truth; reported for inspection).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vdub_studio.bench import CLIPS
from vdub_studio.core.progress import Progress, null_progress

SHIFTS = (0.24, -0.36)


def _open_events(gap: np.ndarray, fps: float, n: int = 3, length: int = 4):
    from vdub_studio.core.events import LipEvent

    centres: list[int] = []
    for t in np.argsort(-gap):
        if all(abs(t - c) > 3 * length for c in centres) and length <= t < len(gap) - length:
            centres.append(int(t))
        if len(centres) == n:
            break
    return [LipEvent((c - length // 2) / fps, (c + length // 2) / fps) for c in sorted(centres)]


def _shifted(audio: np.ndarray, rate: int, shift: float) -> np.ndarray:
    k = int(round(abs(shift) * rate))
    dub = 0.6 * audio[k:] if shift > 0 else np.concatenate([np.zeros(k, audio.dtype), 0.6 * audio])
    return dub + 1e-3 * np.random.default_rng(3).standard_normal(len(dub))


def run(*, testdata: Path, progress: Progress | None = None, clips: tuple[str, ...] = CLIPS) -> dict:
    """Fit, enforce and align on each clip; see the module docstring for the figures."""
    from vdub_studio.capture import track_clip
    from vdub_studio.media.audio import read_audio
    from vdub_studio.core.face_geometry import inner_lip_gap, is_closed
    from vdub_studio.synthesis.enforce import enforce_events, event_frames
    from vdub_studio.synthesis.face_model import fit_face_model, synthesise_geometry
    from vdub_studio.synthesis.timeline import estimate_offset

    progress = progress or null_progress()
    per_clip: dict[str, dict] = {}
    audios: dict[str, tuple[np.ndarray, int]] = {}
    for i, name in enumerate(clips):
        path = Path(testdata) / "video" / name
        if not path.is_file():
            continue
        sub = progress.sub(i / len(clips), (i + 1) / len(clips), f"motion: {name}")
        track = track_clip(path, progress=sub.sub(0.0, 0.8))
        model = fit_face_model(track)
        strict = fit_face_model(track, guard=2)
        beta = np.nan_to_num(track.blendshapes.astype(np.float64))
        gap0 = inner_lip_gap(synthesise_geometry(model, beta))
        events = _open_events(gap0, track.fps)
        inside = np.concatenate([event_frames(e, track.fps, track.n_frames) for e in events])
        res = enforce_events(model, beta, events, fps=track.fps)
        mesh = synthesise_geometry(model, res.beta)
        if res.uses_corrective:
            mesh = mesh + res.corrective_displacements()
        gap = inner_lip_gap(mesh)
        audio, rate = read_audio(path, rate=16000)
        audios[name] = (audio, rate)
        errs, confs = [], []
        for s in SHIFTS:
            est = estimate_offset(audio, _shifted(audio, rate, s), rate)
            errs.append(abs(est.seconds - s) * 1000.0)
            confs.append(est.confidence)
        per_clip[name] = {
            "frames": track.n_frames,
            "r2_lips": round(model.r2_lips, 4),
            "r2_all": round(model.r2_all, 4),
            "r2_lips_guard2": round(strict.r2_lips, 4),
            "dropped_curves": len(model.dropped),
            "open_gap_before": round(float(gap0[inside].mean()), 4),
            "closure_rate": round(float(np.mean(is_closed(gap[inside]))), 4),
            "corrective": bool(res.uses_corrective),
            "offset_error_ms": round(max(errs), 2),
            "offset_confidence_min": round(min(confs), 3),
        }
        sub.update(1.0, None)
    out: dict = {"clips": per_clip}
    if per_clip:
        r2 = [c["r2_lips"] for c in per_clip.values()]
        out.update(
            r2_lips_min=min(r2), r2_lips_median=float(np.median(r2)),
            closure_rate_min=min(c["closure_rate"] for c in per_clip.values()),
            offset_error_ms_max=max(c["offset_error_ms"] for c in per_clip.values()),
        )
    if "grid_bbaf2n.mpg" in audios and "grid_pwij3p.mpg" in audios:
        (a, rate), (d, _) = audios["grid_bbaf2n.mpg"], audios["grid_pwij3p.mpg"]
        est = estimate_offset(a, d, rate)
        out["dub_offset_s"] = round(est.seconds, 3)
        out["dub_offset_confidence"] = round(est.confidence, 3)
    progress.update(1.0, None, "motion: done")
    return out
