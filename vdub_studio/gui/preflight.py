"""The pre-flight panel: what to check about a shot before trusting the pipeline.

:func:`preflight_checks` is plain NumPy over the face tracks, so it is tested
without a window; the panel only shows its rows.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from PySide6.QtCore import Signal
from PySide6.QtGui import QColor
from PySide6.QtWidgets import QLabel, QTableWidget, QTableWidgetItem, QVBoxLayout, QWidget

from vdub_studio.core.face_geometry import mouth_width
from vdub_studio.gui.face_picker import ROLES, FacePicker, chosen_index

from vdub_studio.gui.session_access import session_tracks
from vdub_studio.pipeline.footage import FADE_FRAMES, MAX_PITCH_DEG, MAX_YAW_DEG, footage_policy


@dataclass(frozen=True)
class Check:
    """One row: what, the value as text, and ``ok`` / ``warn`` / ``bad``."""

    name: str
    value: str
    level: str = "ok"


def _footage_checks(tr, params, occlusion=None) -> list[Check]:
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


def _track_checks(role: str, tr, params=None, occlusion=None) -> list[Check]:
    out = []
    n = tr.n_frames
    faces = int(np.max(tr.face_count)) if n else 0
    out.append(Check(f"{role}: faces seen", str(faces), "warn" if faces > 1 else "bad" if faces == 0 else "ok"))
    missing = int(np.count_nonzero(~tr.valid))
    out.append(Check(f"{role}: frames without a face", f"{missing} of {n}",
                     "bad" if missing == n else "warn" if missing else "ok"))
    v = tr.valid
    if v.any():
        pol = footage_policy(tr, _Limits() if params is None else params)
        yaw, pitch = pol.yaw[v], pol.pitch[v]
        out.append(Check(f"{role}: yaw range", f"{yaw.min():.0f}..{yaw.max():.0f} deg",
                         "warn" if np.abs(yaw).max() > pol.max_yaw_deg else "ok"))
        out.append(Check(f"{role}: pitch range", f"{pitch.min():.0f}..{pitch.max():.0f} deg",
                         "warn" if np.abs(pitch).max() > pol.max_pitch_deg else "ok"))
        width = float(np.median(mouth_width(np.asarray(tr.landmarks)[v][:, :, :2])))
        out.append(Check(f"{role}: mouth width", f"{width:.0f} px", "warn" if width < 40 else "ok"))
        if role == "target":
            out.extend(_footage_checks(tr, _Limits() if params is None else params, occlusion))
    return out


class _Limits:
    """The policies' default parameters, for a pre-flight without a project."""

    max_yaw_deg, max_pitch_deg, fade_frames, keep_occluders = MAX_YAW_DEG, MAX_PITCH_DEG, FADE_FRAMES, True


def timing_checks(analysis: dict | None) -> list[Check]:
    """Cuts in the target, where the dubber sits and the suggested offset (shown, never applied here),
    from the analysis summary."""
    from vdub_studio.pipeline.timing import MIN_SUGGESTION_CONFIDENCE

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


def preflight_checks(*, target=None, dubber=None, target_fps: float | None = None,
                     dubber_fps: float | None = None, target_s: float | None = None,
                     dubber_s: float | None = None, analysis: dict | None = None,
                     audio_driven: dict | None = None, params=None, occlusion=None,
                     speakers: dict | None = None) -> list[Check]:
    """Rows of the pre-flight panel from two FaceTracks (either may be None), clip facts and the analysis summary.

    ``audio_driven`` (a project without a dubber clip) is the analysis summary or
    ``{}``: the panel says the motion comes from the stem, and how reliably.
    ``params`` (the project's MethodParams) sets the real-footage limits (their defaults without it);
    ``occlusion`` is the target's occlusion test (pipeline/footage.py ``cached_occlusion``), None before it ran;
    ``speakers`` maps a role to the capture's speaking-face record (``project.extra["target_speaker"]``).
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
                scores = ", ".join("?" if v is None else f"{v:.2f}" for v in spk.get("scores", []))
                ranked = sorted((v for v in spk.get("scores", []) if v is not None), reverse=True)
                clear = len(ranked) < 2 or ranked[0] - ranked[1] >= 0.1
                rows.append(Check(f"{role}: speaking face", f"face {spk['face'] + 1} from the left (mouth against "
                                  f"the dialogue: {scores})" + ("" if clear else "; close: check it"),
                                  "ok" if clear else "warn"))
    if audio_driven is None:  # an audio-driven stem is never placed: nothing to check
        rows.extend(timing_checks(analysis))
    return rows


def consent_check(records) -> Check:
    """The consent row: exports name the performer's agreement, so a missing record is a warning."""
    if records:
        return Check("consent records", f"{len(records)} ({', '.join(r.performer for r in records)})")
    return Check("consent records", "none: record the performer's consent (File > Consent records)", "warn")


LEVEL_COLOURS = {"ok": QColor(90, 200, 110), "warn": QColor(240, 190, 60), "bad": QColor(230, 80, 70)}


class PreflightPanel(QWidget):
    """Table of pre-flight checks, coloured by severity; below it the face pickers of clips with several faces."""

    face_chosen = Signal(str, int)   #: (role, face index from the left) clicked by the editor

    def __init__(self, parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.table = QTableWidget(0, 2)
        self.table.setHorizontalHeaderLabels(["check", "value"])
        self.table.horizontalHeader().setStretchLastSection(True)
        self.table.verticalHeader().hide()
        lay = QVBoxLayout(self)
        lay.addWidget(self.table, 1)
        legend = QLabel("<span style='color:#5ac86e'>green: fine</span> &nbsp; "
                        "<span style='color:#f0be3c'>amber: check it</span> &nbsp; "
                        "<span style='color:#e65046'>red: the shot cannot be dubbed as it is</span>")
        legend.setWordWrap(True)
        lay.addWidget(legend)
        self.faces_layout = QVBoxLayout()
        lay.addLayout(self.faces_layout)
        self.checks: list[Check] = []
        self.pickers: dict[str, FacePicker] = {}
        self.face_labels: dict[str, QLabel] = {}
        self._scan: dict = {}

    def show_faces(self, scan: dict, choices: dict) -> list[str]:
        """Show a picker per clip whose first frame has more than one face; returns those roles.

        ``scan`` is :func:`~vdub_studio.gui.face_picker.scan_faces`' result,
        ``choices`` maps a role to its stored choice (``project.extra``).
        """
        self._scan = dict(scan)
        for w in list(self.pickers.values()) + list(self.face_labels.values()):
            self.faces_layout.removeWidget(w)
            w.deleteLater()
        self.pickers.clear()
        self.face_labels.clear()
        for role in ROLES:
            if role not in scan or len(scan[role][1]) < 2:
                continue
            rgb, boxes = scan[role]
            label = QLabel()
            label.setWordWrap(True)
            picker = FacePicker(role, rgb, boxes, chosen_index(choices.get(role), boxes))
            picker.face_chosen.connect(self.face_chosen)
            self.face_labels[role], self.pickers[role] = label, picker
            self.faces_layout.addWidget(label)
            self.faces_layout.addWidget(picker)
        self.set_choices(choices)
        return list(self.pickers)

    def set_choices(self, choices: dict) -> None:
        """Highlight the stored choices (after a pick, an undo or a redo)."""
        for role, picker in self.pickers.items():
            picker.chosen = chosen_index(choices.get(role), picker.boxes)
            picker.update()
            k = len(picker.boxes)
            which = "not chosen yet (the capture follows its default)" if picker.chosen is None \
                else f"face {picker.chosen + 1}"
            self.face_labels[role].setText(f"<b>{role}</b>: {k} faces in the first frame; dubbing {which}. "
                                           "Click a face to choose it.")

    def show_checks(self, checks: list[Check]) -> None:
        self.checks = list(checks)
        self.table.setRowCount(len(checks))
        for i, c in enumerate(checks):
            a, b = QTableWidgetItem(c.name), QTableWidgetItem(c.value)
            b.setForeground(LEVEL_COLOURS[c.level])
            self.table.setItem(i, 0, a)
            self.table.setItem(i, 1, b)
        self.table.resizeColumnToContents(0)

    def update_from(self, session) -> None:
        """Recompute from what the session knows now."""
        tracks = session_tracks(session)
        tb = session.timebase
        info = getattr(session, "dubber_info", None)
        dubber_fps = float(info.fps) if info is not None and getattr(info, "fps", None) else None
        dubber_s = float(info.duration) if info is not None and getattr(info, "duration", None) else None
        consent = getattr(getattr(session, "project", None), "consent", None)
        self.show_checks(preflight_checks(target=tracks["target"], dubber=tracks["dubber"],
                                          target_fps=float(tb.fps), dubber_fps=dubber_fps,
                                          target_s=tb.duration, dubber_s=dubber_s,
                                          analysis=getattr(getattr(session, "project", None), "extra", {}).get("analysis"),
                                          audio_driven=_audio_driven(session),
                                          params=getattr(getattr(session, "project", None), "params", None),
                                          occlusion=_occlusion(session, tracks["target"]),
                                          speakers={r: getattr(getattr(session, "project", None), "extra", {})
                                                    .get(f"{r}_speaker") for r in ("target", "dubber")})
                         + ([] if consent is None else [consent_check(consent)]))


def _audio_driven(session) -> dict | None:
    """The analysis summary of an audio-driven project (``{}`` before the analysis), None otherwise."""
    project = getattr(session, "project", None)
    if project is None or getattr(project, "dubber", True) is not None:
        return None
    return dict(project.extra.get("analysis", {}))


def _occlusion(session, track):
    """The target's occlusion test if a render has run it (read from the cache, never computed here)."""
    project = getattr(session, "project", None)
    if project is None or track is None or not hasattr(project, "cache_dir"):
        return None
    from vdub_studio.pipeline.footage import cached_occlusion

    try:
        return cached_occlusion(project, track)
    except (OSError, ValueError, AttributeError):
        return None
