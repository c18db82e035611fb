"""The whole hand-off of a reel in one call: the reel file, the timeline and the QC report, checked together.

``reel render REEL -o OUT [--otio T] [--report R]`` is this one function
(``docs/reels.md``, "Delivery"): every output is checked against every
input and against the others before any work, and a run that fails or is
cancelled removes what it wrote, so the user gets all three or none of them.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from vdub_studio.core.progress import Progress, null_progress
from vdub_studio.core.safety import CreatedPaths, Output, check_outputs
from vdub_studio.media.conform import codec_spec
from vdub_studio.pipeline.reel_delivery import DeliveryResult, ShotCut, render_reel
from vdub_studio.pipeline.reel_report import write_report
from vdub_studio.pipeline.reel_timeline import EDL_SUFFIXES, OTIO_SUFFIXES, write_otio


@dataclass(frozen=True)
class Handoff:
    """What :func:`deliver` wrote."""

    delivery: DeliveryResult
    timeline: Path | None
    report: Path | None


def deliver(picture: str | os.PathLike, shots: Sequence[ShotCut], stem: str | os.PathLike | None,
            out: str | os.PathLike, *, codec: str = "prores_hq", otio: str | os.PathLike | None = None,
            report: str | os.PathLike | None = None, overwrite: bool = False, provenance: bool = True,
            progress: Progress | None = None) -> Handoff:
    """Write the reel (:func:`render_reel`), and optionally its timeline and its QC report.

    Parameters
    ----------
    picture, shots, stem, out, codec
        As for :func:`~vdub_studio.pipeline.reel_delivery.render_reel`.
    otio : path-like, optional
        ``.otio`` (or ``.edl``) timeline (:func:`~vdub_studio.pipeline.reel_timeline.write_otio`).
    report : path-like, optional
        ``.html`` QC report (:func:`~vdub_studio.pipeline.reel_report.write_report`).
    overwrite : bool
        Whether existing outputs may be replaced.
    provenance : bool
        Sign the reel file (see :func:`~vdub_studio.pipeline.reel_delivery.render_reel`).
    progress : Progress, optional

    Returns
    -------
    Handoff

    Raises
    ------
    VdubError
        Before any work, for any output that is an input, another output, exists
        (without ``overwrite``) or has the wrong suffix; later errors remove what
        this run wrote.
    """
    progress = progress or null_progress()
    spec = codec_spec(codec)
    outs = [Output(Path(out), "-o", suffixes=spec.suffixes)]
    if otio is not None:
        outs.append(Output(Path(otio), "--otio", suffixes=OTIO_SUFFIXES + EDL_SUFFIXES))
    if report is not None:
        outs.append(Output(Path(report), "--report", suffixes=(".html", ".htm")))
    inputs = [("picture", Path(picture)), ("dub stem", None if stem is None else Path(stem))]
    inputs += [(f"render of shot {s.name}", s.media) for s in shots if s.media is not None]
    check_outputs(outs, inputs=inputs, projects=[s.project for s in shots if s.project is not None],
                  overwrite=overwrite)
    created = CreatedPaths()
    existed = {o.path: o.path.exists() for o in outs}
    try:
        for o in outs:
            created.mkdir(o.path.parent)
        res = render_reel(picture, shots, stem, out, codec=spec.name, overwrite=overwrite, provenance=provenance,
                          progress=progress.sub(0.0, 0.8, "writing the reel"))
        if not existed[Path(out)]:
            created.add(out)
        timeline = None
        if otio is not None:
            timeline = write_otio(picture, shots, stem, otio, overwrite=overwrite)
            if not existed[Path(otio)]:
                created.add(otio)
        page = None
        if report is not None:
            page = write_report(shots, report, picture=picture, overwrite=overwrite,
                                progress=progress.sub(0.8, 1.0, "writing the report"))
    except BaseException:
        created.remove()
        raise
    progress.update(1.0)
    return Handoff(res, timeline, page)


#: Where ``reel render --format F`` puts a shot's render (``pipeline/reel_batch.py:render_path``).
RENDER_NAMES = {"png": "{name}", "prores": "{name}.mov", "mp4": "{name}.mp4"}


def shot_cuts(reel, *, fmt: str | None = None, quality: bool = False,
              progress: Progress | None = None) -> list[ShotCut]:
    """The shots of a :class:`~vdub_studio.core.reel.Reel` as delivery sees them.

    A shot's media is its render in ``renders/`` (a PNG sequence folder, a
    ``.mov`` or an ``.mp4``; the render in ``fmt`` first) unless it is skipped,
    failed or not rendered;
    its figures are :func:`~vdub_studio.pipeline.reel_report.shot_figures` of its
    shot project (with ``quality``: the composite re-tracked).
    """
    from vdub_studio.core.reel import ShotStatus
    from vdub_studio.pipeline.reel_report import shot_figures

    progress = progress or null_progress()
    out = []
    for i, s in enumerate(reel.shots):
        media = None
        if s.status != ShotStatus.SKIPPED and not s.error:
            order = [RENDER_NAMES[fmt]] if fmt in RENDER_NAMES else []
            for pattern in order + [p for p in RENDER_NAMES.values() if p not in order]:
                cand = reel.folder / "renders" / pattern.format(name=s.name)
                if (cand.is_dir() and (cand / "frame_000000.png").is_file()) or cand.is_file():
                    media = cand
                    break
        project = reel.shot_project(s)
        has_project = (project / "project.json").is_file()
        figures = shot_figures(project, quality=quality and media is not None) if has_project else {}
        out.append(ShotCut(s.name, s.start, s.stop, media, status=s.status, figures=figures, notes=s.notes,
                           skip_reason=s.skip_reason, error=s.error, project=project if has_project else None))
        progress.update(i + 1, len(reel.shots), message=s.name)
    return out
