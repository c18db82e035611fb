"""``quality`` benchmark: how well the composite follows the dub, and what it leaves untouched.

For each pair (the GRID pair with its script, the 512 x 512 pair without one)
a project is made in a temporary folder and analysed with the real pipeline.
Then every frame is rendered (before encoding) and re-tracked with the same
tracker as the input, and compared with the untouched target under the same
dubbed audio (docs/method.md section 7):

``closure_hit_rate`` / ``closure_hit_rate_untouched``
    Fraction of the dub's bilabial events in which the re-tracked inner-lip gap
    falls to :data:`~vdub_studio.core.face_geometry.TRACKED_CLOSED_RATIO` of the mouth width
    (one frame of slack each side).
``open_corr`` / ``open_corr_untouched``
    Pearson correlation of the mouth-opening curve with the dubber's, mapped
    onto the target timeline.
``silence_motion`` / ``silence_motion_untouched``
    Mean frame-to-frame change of the opening inside silences of 300 ms or more
    of the dub (lower is stiller).
``self_reenactment_psnr``
    The actor driven by the actor's own performance (the target used as its own
    dubber): PSNR of the changed region against the input, in dB.
``outside_mask_identical``
    Every pixel outside each frame's change region equals the decoded input.
``region_below_eyes``
    The change region lies below the eyes in every frame (lower face and neck only).
``flicker_ratio``
    Mean absolute frame-to-frame change in the mouth box of the composite over the input's.
``seam_contrast_ratio``
    Mean absolute intensity step across the inner-lip contour of the composite
    (its rendered contour) over the same across the original frames' (their
    tracked contour), :func:`~vdub_studio.pipeline.metrics.seam_step`: above 1,
    the seam between the rendered lips and the interior is harsher than the
    original's lip edge (aim at most 1.15).

Beside the pairs, ``footage`` holds the real-footage figures
(:mod:`vdub_studio.bench.footage`): ``occluder_identical`` (a pasted occluder
comes out bit for bit) and ``cut_detected`` (a joined clip's hard cut is found
and refused); both are also copied to the top level.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from vdub_studio.core.progress import Progress, null_progress

PAIRS = {
    "grid": ("grid_bbaf2n.mpg", "grid_pwij3p.mpg", "place white in j three please"),
    "hdtf": ("sadtalker_WDA_KatieHill_000.mp4", "sadtalker_WDA_AlexandriaOcasioCortez_000.mp4", None),
}


def _analysed_project(folder: Path, target: Path, dubber: Path, script: str | None, progress: Progress):
    from vdub_studio.core.project import Project
    from vdub_studio.pipeline.dub import analyse, build_renderer

    proj = Project.create(folder, target, dubber, script=script)
    res = analyse(proj, progress=progress.sub(0.0, 0.6, "analysis"))
    renderer = build_renderer(proj, target=res["target_track"], motion=res["motion"],
                              progress=progress.sub(0.6, 1.0, "appearance"))
    return proj, res, renderer


def _pair_figures(testdata: Path, name: str, work: Path, progress: Progress) -> dict:
    from vdub_studio.media import probe
    from vdub_studio.pipeline.metrics import composite_quality

    tname, dname, script = PAIRS[name]
    target, dubber = testdata / "video" / tname, testdata / "video" / dname
    proj, res, renderer = _analysed_project(work / f"{name}.vdub", target, dubber, script, progress.sub(0, 0.3))
    try:
        fig = composite_quality(proj, res["target_track"], res["dubber_track"], res["motion"], renderer,
                                dubber_fps=float(probe(dubber).fps),
                                progress=progress.sub(0.3, 0.6, "rendering + re-tracking"))
    finally:
        renderer.close()
    # self-reenactment: the actor as its own dubber
    proj_s, res_s, renderer_s = _analysed_project(work / f"{name}-self.vdub", target, target, script,
                                                  progress.sub(0.6, 0.8, "self-reenactment"))
    try:
        self_fig = composite_quality(proj_s, res_s["target_track"], res_s["dubber_track"], res_s["motion"],
                                     renderer_s, dubber_fps=float(probe(target).fps),
                                     progress=progress.sub(0.8, 1.0, "self-reenactment render"))
    finally:
        renderer_s.close()
    motion = res["motion"]
    fig.update({
        "target": tname, "dubber": dname, "script": bool(script),
        "self_reenactment_psnr": self_fig["changed_region_psnr"],
        "outside_mask_identical": bool(fig["outside_mask_identical"] and self_fig["outside_mask_identical"]),
        "dubber_offset_s": motion.offset_s,
        "r2_lips_target": float(motion.target_model.r2_lips),
    })
    return fig


def run(*, testdata: Path, progress: Progress | None = None, pairs=tuple(PAIRS), footage: bool = True) -> dict:
    """Run the quality benchmark; return one object per pair and the real-footage figures (see the module docstring)."""
    from vdub_studio.bench.footage import cut_detected, occluder_identical

    progress = progress or null_progress()
    out: dict = {"benchmark": "quality"}
    n = len(pairs) + (1 if footage else 0)
    with tempfile.TemporaryDirectory(prefix="vdub-quality-") as tmp:
        for k, name in enumerate(pairs):
            out[name] = _pair_figures(Path(testdata), name, Path(tmp),
                                      progress.sub(k / n, (k + 1) / n, name))
        if footage:
            fig = {**cut_detected(Path(testdata), Path(tmp) / "cut"),
                   **occluder_identical(Path(testdata), Path(tmp) / "occluder", progress.sub((n - 1) / n, 1.0))}
            out["footage"] = fig
            out["occluder_identical"], out["cut_detected"] = fig["occluder_identical"], fig["cut_detected"]
    return out
