"""The QC report of a reel: one self-contained HTML file, every shot with its status, pictures, figures and flags.

``docs/reels.md`` ("Delivery") shows one. For every shot the report gives its
record frames and timecode, its status and note, a thumbnail of the picture
and of the dubbed render at the shot's middle frame, the contact sheet of its
closures (:func:`~vdub_studio.pipeline.contact.contact_sheet`, drawn from the
shot project), the quality figures of
:func:`~vdub_studio.pipeline.metrics.composite_quality` beside their value on
the untouched shot, and the flags a reviewer must look at
(:func:`shot_flags`). Images are inlined as ``data:`` URIs, so the file can be
mailed or archived alone. The document is well-formed XHTML-compatible HTML5.
"""

from __future__ import annotations

import base64
import html
import os
import tempfile
from collections.abc import Mapping, Sequence
from fractions import Fraction
from pathlib import Path

import numpy as np

from vdub_studio.core.errors import VdubError
from vdub_studio.core.progress import Progress, null_progress
from vdub_studio.core.safety import Output, check_outputs
from vdub_studio.pipeline.reel_delivery import ShotCut, check_shots, picture_start_frame

#: A take placed with a correlation below this is flagged (the refusal threshold is ``timing.MIN_MATCH``).
LOW_PLACEMENT = 0.5
#: Head yaw beyond which the frontal face model degrades (docs/method.md section 8).
TURNED_AWAY_DEG = 45.0
#: Width of the thumbnails in pixels.
THUMB_WIDTH = 240

#: The figures shown, in order: (key, label, key of the untouched shot's value, format).
FIGURES = (
    ("closure_hit_rate", "closure hit rate", "closure_hit_rate_untouched", "{:.0%}"),
    ("open_corr", "opening correlation with the dubber", "open_corr_untouched", "{:.2f}"),
    ("flicker_ratio", "mouth flicker (composite / original)", None, "{:.2f}"),
    ("bilabial_events", "bilabial closures", None, "{:.0f}"),
    ("placement_confidence", "take placement confidence", None, "{:.2f}"),
    ("tracked_fraction", "frames with a tracked face", None, "{:.1%}"),
    ("max_abs_yaw_deg", "largest head yaw", None, "{:.0f} deg"),
)


def shot_figures(project: str | os.PathLike, *, quality: bool = False,
                 progress: Progress | None = None) -> dict[str, float]:
    """The figures of a shot project: tracking, head pose, placement, closures, and optionally the quality run.

    Without rendering anything it reads the actor's face track (its valid
    frames, the longest run without a face, the largest yaw) and the analysis
    summary (the take's placement confidence when it was found in the stem, the
    bilabial events); figures of an earlier quality run that an
    older version kept in the project's document are merged in. With ``quality`` the composite is
    rendered and re-tracked (:func:`~vdub_studio.pipeline.metrics.composite_quality`,
    about as long as a render of the shot), for projects with a dubber clip.

    Raises
    ------
    ProjectError
        If ``project`` is not a project folder.
    """
    from vdub_studio.core.project import Project
    from vdub_studio.core.performance import head_angles
    from vdub_studio.pipeline.graph import stored_summary
    from vdub_studio.pipeline.stages import load_track

    proj = Project.load(Path(project))
    out: dict[str, float] = {}
    analysis = stored_summary(proj)
    if "placement_lag_samples" in analysis:   # the take was found in the stem (not placed by rule or by hand)
        out["placement_confidence"] = float(analysis["placement_confidence"])
    bilabial = (analysis.get("events_by_kind") or {}).get("bilabial")
    if bilabial is not None:
        out["bilabial_events"] = float(bilabial)
    track = load_track(proj, "target")
    if track is not None and track.n_frames:
        valid = np.asarray(track.valid, bool)
        out["tracked_fraction"] = float(valid.mean())
        out["longest_gap_frames"] = float(_longest_false(valid))
        if valid.any():
            yaw = np.degrees(head_angles(np.asarray(track.rotation)[valid])[:, 0])
            out["max_abs_yaw_deg"] = float(np.max(np.abs(yaw)))
    measured = dict(proj.legacy.get("metrics") or {})   # figures an older version kept in the document
    if quality and track is not None and proj.dubber is not None:
        from vdub_studio.pipeline.session import Session

        session = Session.open(Path(project))
        try:
            if session.analysed:
                measured.update(session.metrics(progress=progress))
        finally:
            session.close()
    for k, v in measured.items():
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            out[k] = float(v)
    return out


def _longest_false(valid: np.ndarray) -> int:
    """Length of the longest run of False in a boolean array.

    Examples
    --------
    >>> _longest_false(np.array([True, False, False, True, False]))
    2
    """
    best = run = 0
    for v in valid:
        run = 0 if v else run + 1
        best = max(best, run)
    return best


def shot_flags(figures: Mapping[str, float]) -> tuple[str, ...]:
    """What a reviewer must look at in a shot, from its figures (see :data:`FIGURES` for the keys).

    Examples
    --------
    >>> shot_flags({"placement_confidence": 0.3, "closure_hit_rate": 0.5, "bilabial_events": 4})
    ('low-confidence placement (0.30)', 'missed closures: 2 of 4')
    """
    def get(key: str) -> float | None:
        v = figures.get(key)
        return None if v is None or not np.isfinite(float(v)) else float(v)

    flags = []
    conf = get("placement_confidence")
    if conf is not None and conf < LOW_PLACEMENT:
        flags.append(f"low-confidence placement ({conf:.2f})")
    yaw = get("max_abs_yaw_deg")
    if yaw is not None and yaw > TURNED_AWAY_DEG:
        flags.append(f"face turned away (yaw up to {yaw:.0f} deg)")
    tracked = get("tracked_fraction")
    if tracked is not None and tracked < 1.0:
        gap = get("longest_gap_frames")
        flags.append(f"tracking gaps: face found in {tracked:.0%} of the frames"
                     + (f", longest gap {gap:.0f} frames" if gap else ""))
    hit, events = get("closure_hit_rate"), get("bilabial_events")
    if hit is not None and hit < 1.0:
        flags.append(f"missed closures: {round((1 - hit) * events)} of {events:.0f}" if events
                     else f"missed closures: hit rate {hit:.0%}")
    return tuple(flags)


# ------------------------------------------------------------------ pictures


def _data_uri(rgb: np.ndarray, fmt: str = ".jpg") -> str:
    import cv2

    params = [cv2.IMWRITE_JPEG_QUALITY, 88] if fmt == ".jpg" else []
    ok, buf = cv2.imencode(fmt, cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2BGR), params)
    if not ok:
        raise VdubError("cannot encode a picture of the report")
    mime = "image/jpeg" if fmt == ".jpg" else "image/png"
    return f"data:{mime};base64,{base64.b64encode(buf.tobytes()).decode('ascii')}"


def _thumb(path: Path, t: int) -> np.ndarray:
    import cv2

    from vdub_studio.media.conform import source_frame

    rgb = source_frame(path, t)
    h, w = rgb.shape[:2]
    return cv2.resize(rgb, (THUMB_WIDTH, max(1, round(h * THUMB_WIDTH / w))), interpolation=cv2.INTER_AREA)


def _contact_sheet(project: Path) -> str | None:
    """The closures' contact sheet of an analysed shot project as a data URI (None if it is not analysed)."""
    from vdub_studio.pipeline.contact import contact_sheet
    from vdub_studio.pipeline.session import Session

    session = Session.open(project)
    try:
        if not session.analysed:
            return None
        with tempfile.TemporaryDirectory(prefix="vdub-report-") as d:
            import cv2

            png = contact_sheet(session, Path(d) / "sheet.png", cell=120)
            sheet = cv2.cvtColor(cv2.imread(str(png)), cv2.COLOR_BGR2RGB)
            return _data_uri(sheet)   # JPEG: a tenth of the PNG's size, for a report of many shots
    finally:
        session.close()


# ------------------------------------------------------------------ the document

_CSS = """
body{font-family:system-ui,sans-serif;margin:24px;background:#1e1f22;color:#e6e6e6}
h1{font-size:20px;margin:0 0 4px} h2{font-size:16px;margin:0}
table{border-collapse:collapse} td,th{padding:3px 10px;text-align:left;border-bottom:1px solid #3a3b3f}
.shot{border:1px solid #3a3b3f;border-radius:6px;padding:12px;margin:16px 0;background:#26272b}
.badge{display:inline-block;padding:1px 8px;border-radius:9px;font-size:12px;margin-left:8px}
.approved{background:#2e7d32}.needs-review{background:#c77700}.analysed{background:#1565c0}
.pending{background:#555}.skipped{background:#444;color:#bbb}
.flags{color:#ffb74d;margin:6px 0} .ok{color:#81c784;margin:6px 0}
.thumbs img{border:1px solid #444} .sheet{max-width:100%;margin-top:8px}
.muted{color:#999;font-size:12px} a{color:#90caf9}
figure{display:inline-block;margin:0 8px 0 0} figcaption{font-size:12px;color:#bbb}
"""


def _fmt(value, fmt: str) -> str:
    try:
        v = float(value)
    except (TypeError, ValueError):
        return "-"
    return "-" if not np.isfinite(v) else fmt.format(v)


def _figure_rows(figures: Mapping[str, float]) -> str:
    rows = []
    for key, label, base, fmt in FIGURES:
        if key not in figures:
            continue
        was = f" (untouched: {_fmt(figures.get(base), fmt)})" if base and base in figures else ""
        rows.append(f"<tr><td>{html.escape(label)}</td><td>{_fmt(figures[key], fmt)}{html.escape(was)}</td></tr>")
    return f"<table>{''.join(rows)}</table>" if rows else '<p class="muted">no quality figures yet</p>'


def _timecode(frame: int, fps: Fraction | None, start: int) -> str:
    from vdub_studio.core.timecode import frame_to_timecode

    return "" if fps is None else frame_to_timecode(start + frame, fps)


def write_report(shots: Sequence[ShotCut], out_html: str | os.PathLike, *, picture: str | os.PathLike | None = None,
                 title: str | None = None, overwrite: bool = False, progress: Progress | None = None) -> Path:
    """Write the reel's QC report (see the module's text) to ``out_html``.

    Parameters
    ----------
    shots : sequence of ShotCut
        Every shot of the reel. A shot's ``flags`` are shown, and those
        :func:`shot_flags` derives from its ``figures`` are added.
    out_html : path-like
        The ``.html`` file to write (atomically).
    picture : path-like, optional
        The reel's picture: thumbnails and record timecodes come from it.
    title : str, optional
        The report's title (default: the picture's name).
    overwrite : bool
        Whether an existing ``out_html`` may be replaced.
    progress : Progress, optional
        Updated once per shot.

    Returns
    -------
    Path

    Raises
    ------
    VdubError
        For an output that is an input or exists (without ``overwrite``), or shots that overlap.
    """
    from vdub_studio.core.atomic import atomic_path
    from vdub_studio.media import probe

    progress = progress or null_progress()
    out = Path(out_html)
    inputs = [("picture", None if picture is None else Path(picture))]
    inputs += [(f"render of shot {s.name}", s.media) for s in shots if s.media is not None]
    check_outputs([Output(out, "-o", suffixes=(".html", ".htm"))], inputs=inputs,
                  projects=[s.project for s in shots if s.project is not None], overwrite=overwrite)
    fps, tc0, n = None, 0, None
    if picture is not None:
        info = probe(picture)
        fps, n = Fraction(info.fps), info.timeline_frames
        tc0 = picture_start_frame(Path(picture), fps)
    ordered = check_shots(shots, n if n is not None else max((s.stop for s in shots), default=1))
    counts: dict[str, int] = {}
    for s in ordered:
        counts[s.status] = counts.get(s.status, 0) + 1
    name = title or (Path(picture).stem if picture is not None else "reel")
    parts = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8" />',
             f"<title>QC report: {html.escape(name)}</title><style>{_CSS}</style></head><body>",
             f"<h1>QC report: {html.escape(name)}</h1>",
             '<p class="muted">' + html.escape(", ".join(f"{v} {k}" for k, v in sorted(counts.items()))
                                              + f"; {len(ordered)} shots") + "</p>",
             "<table><tr><th>shot</th><th>record</th><th>status</th><th>flags</th></tr>"]
    flags_of = {s.name: tuple(dict.fromkeys((*((f"failed: {s.error}",) if s.error else ()), *s.flags,
                                             *shot_flags(s.figures)))) for s in ordered}
    for s in ordered:
        rec = f"{_timecode(s.start, fps, tc0)} - {_timecode(s.stop, fps, tc0)}" if fps else f"{s.start}-{s.stop - 1}"
        parts.append(f'<tr><td><a href="#{html.escape(s.name)}">{html.escape(s.name)}</a></td><td>{rec}</td>'
                     f"<td>{html.escape(s.status)}</td><td>{len(flags_of[s.name])}</td></tr>")
    parts.append("</table>")
    for i, s in enumerate(ordered):
        parts.append(_shot_html(s, flags_of[s.name], picture, fps, tc0))
        progress.update(i + 1, len(ordered), message=s.name)
    parts.append("</body></html>")
    with atomic_path(out, replace=overwrite) as tmp:
        tmp.write_text("\n".join(parts), encoding="utf-8")
    return out


def _shot_html(s: ShotCut, flags: tuple[str, ...], picture, fps, tc0: int) -> str:
    mid = s.start + s.frames // 2
    cls = s.status.replace(" ", "-")
    rec = (f"frames {s.start}-{s.stop - 1}" + (f", {_timecode(s.start, fps, tc0)} - {_timecode(s.stop, fps, tc0)}"
                                                if fps else ""))
    out = [f'<div class="shot" id="{html.escape(s.name)}"><h2>{html.escape(s.name)}'
           f'<span class="badge {cls}">{html.escape(s.status)}</span></h2>',
           f'<p class="muted">{html.escape(rec)}</p>']
    for label, text in (("skipped", s.skip_reason), ("error", s.error), ("notes", s.notes)):
        if text:
            out.append(f"<p><b>{label}:</b> {html.escape(text)}</p>")
    thumbs = []
    if picture is not None:
        img = _thumb(Path(picture), mid)
        thumbs.append(f'<figure><img src="{_data_uri(img)}" alt="{html.escape(s.name)}: picture, frame {mid}" />'
                      f"<figcaption>picture, frame {mid}</figcaption></figure>")
    if s.media is not None:
        img = _thumb(Path(s.media), mid - s.start)
        thumbs.append(f'<figure><img src="{_data_uri(img)}" alt="{html.escape(s.name)}: dubbed, frame {mid}" />'
                      f"<figcaption>dubbed, frame {mid}</figcaption></figure>")
    if thumbs:
        out.append(f'<div class="thumbs">{"".join(thumbs)}</div>')
    out.append(f'<ul class="flags">{"".join(f"<li>{html.escape(f)}</li>" for f in flags)}</ul>' if flags
               else '<p class="ok">no flags</p>')
    out.append(_figure_rows(s.figures))
    if s.project is not None:
        sheet = _contact_sheet(Path(s.project))
        if sheet is not None:
            out.append(f'<p class="muted">closures: original (T), dubber (D), composite (C)</p>'
                       f'<img class="sheet" src="{sheet}" alt="{html.escape(s.name)}: closures" />')
    out.append("</div>")
    return "".join(out)
