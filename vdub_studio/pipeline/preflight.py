"""Pre-flight: what to check about a shot before trusting the pipeline (the editor's pre-flight panel).

Plain NumPy over the face tracks, the clips' probes and the analysis summary;
:func:`session_checks` gathers them from an editing session. The panel
(``gui/preflight.py``) only shows the rows.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vdub_studio.core.consent import ConsentRecord
from vdub_studio.core.face_geometry import mouth_width
from vdub_studio.core.performance import FaceTrack
from vdub_studio.pipeline import stages
from vdub_studio.pipeline.editing import EditingSession
from vdub_studio.pipeline.footage import FADE_FRAMES, MAX_PITCH_DEG, MAX_YAW_DEG, cached_occlusion, footage_policy
from vdub_studio.pipeline.timing import MIN_SUGGESTION_CONFIDENCE

@dataclass(frozen=True)
class Check:
    """One row: what, the value as text, and ``ok`` / ``warn`` / ``bad``."""

    name: str
    value: str
    level: str = "ok"


def _footage_checks(tr: FaceTrack, params, occlusion=None) -> list[Check]:
    """The target's real-footage policies (pipeline/footage.py): how many frames keep the original, and why.

    Each is amber when it keeps frames: the editor should look at them.
    """
    pol = footage_policy(tr, params, occlusion)
    s = pol.summary()
    fade = f" (faded over {pol.fade_frames} frames)"
    rows = [Check("target: head turn", f"{s['turned_frames']} frames beyond {pol.max_yaw_deg:g} deg yaw / "
                  f"{pol.max_pitch_deg:g} deg pitch keep the original" + (fade if s["turned_frames"] else ""),
                  "warn" if s["turned_frames"] else "ok")]
    edge = s["edge_frames"] or 0
    rows.append(Check("target: face at the frame edge", f"{edge} frames keep the original" + (fade if edge else ""),
                      "warn" if edge else "ok"))
    if occlusion is None:
        rows.append(Check("target: mouth covered", "not checked yet (the first render checks it)"))
    else:
        n, whole = s["occluded_frames"] or 0, s["covered_frames"] or 0
        rows.append(Check("target: mouth covered", f"{n} frames: what covers the mouth keeps its pixels"
                          + (f"; {whole} mostly covered keep the original" if whole else ""),
                          "warn" if n else "ok"))
    return rows


class _Limits:
    """The policies' default parameters, for a pre-flight without a project."""

    max_yaw_deg, max_pitch_deg, fade_frames, keep_occluders = MAX_YAW_DEG, MAX_PITCH_DEG, FADE_FRAMES, True


def _track_checks(role: str, tr: FaceTrack, params=None, occlusion=None) -> list[Check]:
    out = []
    n = tr.n_frames
    faces = int(np.max(tr.face_count)) if n else 0
    out.append(Check(f"{role}: faces seen", str(faces), "warn" if faces > 1 else "bad" if faces == 0 else "ok"))
    missing = int(np.count_nonzero(~tr.valid))
    out.append(Check(f"{role}: frames without a face", f"{missing} of {n}",
                     "bad" if missing == n else "warn" if missing else "ok"))
    v = tr.valid
    if v.any():
        limits = _Limits() if params is None else params
        pol = footage_policy(tr, limits)
        yaw, pitch = pol.yaw[v], pol.pitch[v]
        out.append(Check(f"{role}: yaw range", f"{yaw.min():.0f}..{yaw.max():.0f} deg",
                         "warn" if np.abs(yaw).max() > pol.max_yaw_deg else "ok"))
        out.append(Check(f"{role}: pitch range", f"{pitch.min():.0f}..{pitch.max():.0f} deg",
                         "warn" if np.abs(pitch).max() > pol.max_pitch_deg else "ok"))
        width = float(np.median(mouth_width(np.asarray(tr.landmarks)[v][:, :, :2])))
        out.append(Check(f"{role}: mouth width", f"{width:.0f} px", "warn" if width < 40 else "ok"))
        if role == "target":
            out.extend(_footage_checks(tr, limits, occlusion))
    return out


def _speaker_check(role: str, spk: dict) -> Check:
    """Which face the capture followed as the speaking one, and how clearly it won."""
    scores = ", ".join("?" if v is None else f"{v:.2f}" for v in spk.get("scores", []))
    ranked = sorted((v for v in spk.get("scores", []) if v is not None), reverse=True)
    clear = len(ranked) < 2 or ranked[0] - ranked[1] >= 0.1
    return Check(f"{role}: speaking face", f"face {spk['face'] + 1} from the left (mouth against "
                 f"the dialogue: {scores})" + ("" if clear else "; close: check it"), "ok" if clear else "warn")


def timing_checks(analysis: dict | None) -> list[Check]:
    """Cuts in the target, where the dubber sits and the suggested offset (shown, never applied here),
    from the analysis summary."""
    a = analysis or {}
    if "dubber_offset_s" not in a:
        return [Check("dubber placement", "not analysed yet", "warn")]
    cuts = a.get("target_cuts")
    out = [] if cuts is None else [Check("target: cuts", "none" if not cuts else
                                         "at frame " + ", ".join(map(str, cuts)) + ": dub each shot on its own",
                                         "bad" if cuts else "ok")]
    how = a.get("placement", "")
    conf = a.get("placement_confidence")
    rows = [Check("dubber placement", f"{a['dubber_offset_s']:+.3f} s" + (f" (match {conf:.2f})" if conf else "")
                  + (f": {how}" if how else ""))]
    sug, sc = a.get("suggested_offset_s"), float(a.get("suggestion_confidence") or 0.0)
    if sug is None:
        rows.append(Check("suggested offset", a.get("suggestion_note") or "none"))
    else:
        usable = sc >= MIN_SUGGESTION_CONFIDENCE
        far = usable and abs(sug - a["dubber_offset_s"]) > 0.02
        rows.append(Check("suggested offset", f"{sug:+.3f} s, confidence {sc:.2f}"
                          + ("" if usable else " (low: not offered)") + (", not applied" if far else ""),
                          "warn" if far else "ok"))
    return out + rows


def preflight_checks(*, target: FaceTrack | None = None, dubber: FaceTrack | None = None, target_fps: float | None = None,
                     dubber_fps: float | None = None, target_s: float | None = None,
                     dubber_s: float | None = None, analysis: dict | None = None,
                     audio_driven: dict | None = None, params=None, occlusion=None,
                     speakers: dict | None = None) -> list[Check]:
    """Rows of the pre-flight panel from two FaceTracks (either may be None), clip facts and the analysis summary.

    ``audio_driven`` (a project without a dubber clip) is the analysis summary or
    ``{}``: the panel says the motion comes from the stem, and how reliably.
    ``params`` (the project's MethodParams) sets the real-footage limits (their defaults without it);
    ``occlusion`` is the target's occlusion test (pipeline/footage.py ``cached_occlusion``), None before it ran;
    ``speakers`` maps a role to the capture's speaking-face record (``pipeline/stages.py:speaker_record``).
    """
    rows: list[Check] = []
    if audio_driven is not None:
        phones = audio_driven.get("audio_phones")
        rows.append(Check("motion", audio_driven.get("audio_reliability")
                          or "audio-driven from the dub stem (not analysed yet)",
                          "ok" if phones == "aligned" else "warn"))
    if target_fps:
        rows.append(Check("target fps", f"{target_fps:.3f}"))
    if dubber_fps:
        same = target_fps is None or abs(dubber_fps - target_fps) < 1e-3
        rows.append(Check("dubber fps", f"{dubber_fps:.3f}" + ("" if same else " (resampled)"), "ok" if same else "warn"))
    if target_s and dubber_s:
        d = dubber_s - target_s
        rows.append(Check("length mismatch", f"{d:+.2f} s", "warn" if abs(d) > 0.5 else "ok"))
    for role, tr in (("target", target), ("dubber", dubber)):
        if role == "dubber" and audio_driven is not None:
            continue  # no dubber clip to track
        if tr is None:
            rows.append(Check(f"{role}: face track", "not analysed yet", "warn"))
        else:
            rows.extend(_track_checks(role, tr, params, occlusion if role == "target" else None))
            spk = (speakers or {}).get(role)
            if spk:
                rows.append(_speaker_check(role, spk))
    if audio_driven is None:  # an audio-driven stem is never placed: nothing to check
        rows.extend(timing_checks(analysis))
    return rows


def consent_check(records: list[ConsentRecord] | tuple[ConsentRecord, ...]) -> Check:
    """The consent row: exports name the performer's agreement, so a missing record is a warning."""
    if records:
        return Check("consent records", f"{len(records)} ({', '.join(r.performer for r in records)})")
    return Check("consent records", "none: record the performer's consent (File > Consent records)", "warn")


def session_checks(session: EditingSession) -> list[Check]:
    """Every pre-flight row of what ``session`` knows now (clips, tracks, analysis summary, consent)."""
    project = session.project
    tb = session.timebase
    info = session.dubber_info
    audio_driven = None if project.dubber is not None else dict(session.summary)
    return (preflight_checks(target=session.target_track, dubber=session.dubber_track, target_fps=float(tb.fps),
                             dubber_fps=float(info.fps) if info is not None else None, target_s=tb.duration,
                             dubber_s=float(info.duration) if info is not None else None,
                             analysis=session.summary or None, audio_driven=audio_driven,
                             params=project.params, occlusion=_occlusion(project, session.target_track),
                             speakers={r: stages.speaker_record(project, r) for r in ("target", "dubber")})
            + [consent_check(project.consent)])


def _occlusion(project, track: FaceTrack | None):
    """The target's occlusion test if a render has run it (read from the cache, never computed here)."""
    if track is None:
        return None
    try:
        return cached_occlusion(project, track)
    except (OSError, ValueError, AttributeError):
        return None
