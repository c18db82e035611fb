"""``quality`` benchmark: how well the composite follows the dub, and what it leaves untouched.

For each pair (the GRID pair with its script, the 512 x 512 pair without one)
a project is made in a temporary folder and analysed with the real pipeline.
Then every frame is rendered (before encoding) and re-tracked with the same
tracker as the input, and compared with the untouched target under the same
dubbed audio (DESIGN.md section 4):

``closure_hit_rate`` / ``closure_hit_rate_untouched``
    Fraction of the dub's bilabial events in which the re-tracked inner-lip gap
    falls to :data:`~vdub_studio.pipeline.metrics.HIT_GAP` of the mouth width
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


def _mouth_box(track, t: int, margin: float = 0.25):
    if not track.valid[t]:
        return None
    from vdub_studio.synthesis.lips import OUTER_LOWER, OUTER_UPPER

    p = np.asarray(track.landmarks[t, list(OUTER_UPPER + OUTER_LOWER), :2])
    x0, y0 = p.min(axis=0)
    x1, y1 = p.max(axis=0)
    mx, my = (x1 - x0) * margin, (y1 - y0) * margin + 2
    return (int(max(x0 - mx, 0)), int(max(y0 - my, 0)), int(x1 + mx), int(y1 + my))


def _analysed_project(folder: Path, target: Path, dubber: Path, script: str | None, progress: Progress):
    from vdub_studio.core.project import Project
    from vdub_studio.pipeline.dub import analyse, build_renderer

    proj = Project.create(folder, target, dubber, script=script)
    res = analyse(proj, progress=progress.sub(0.0, 0.6, "analysis"))
    renderer = build_renderer(proj, target=res["target_track"], motion=res["motion"],
                              progress=progress.sub(0.6, 1.0, "appearance"))
    return proj, res, renderer


def _render_and_retrack(proj, res, renderer, progress: Progress) -> dict:
    """Render every frame, check bit-identity outside the change region, and re-track the composite."""
    from vdub_studio.capture import track_faces
    from vdub_studio.media import iter_frames, probe
    from vdub_studio.pipeline.metrics import FlickerMeter, psnr

    info = probe(proj.target_path())
    track = res["target_track"]
    state = {"identical": True, "below_eyes": True, "psnr_sq": [], "changed_frames": 0}
    flick_in, flick_out = FlickerMeter(), FlickerMeter()

    def frames():
        for t, rgb in iter_frames(proj.target_path()):
            out = renderer.render(t, rgb)
            region = out.change_region
            if region is not None:
                state["changed_frames"] += 1
                if not np.array_equal(out.frame[~region], rgb[~region]):
                    state["identical"] = False
                rows = np.flatnonzero(region.any(axis=1))
                eyes = float(np.nanmax(track.landmarks[t, [33, 263, 133, 362], 1]))
                if rows.size and rows.min() < eyes:
                    state["below_eyes"] = False
                if region.any():
                    state["psnr_sq"].append(psnr(out.frame, rgb, region))
            elif not np.array_equal(out.frame, rgb):
                state["identical"] = False
            box = _mouth_box(track, t)
            flick_in.add(rgb, box)
            flick_out.add(out.frame, box)
            yield t, out.frame

    retracked = track_faces(frames(), fps=float(info.fps), width=info.width, height=info.height,
                            n_frames=info.timeline_frames, source="the composite", progress=progress)
    state["retracked"] = retracked
    state["flicker_ratio"] = flick_out.value / flick_in.value if flick_in.value > 0 else float("nan")
    return state


def _pair_figures(testdata: Path, name: str, work: Path, progress: Progress) -> dict:
    from vdub_studio.media import probe, read_audio
    from vdub_studio.pipeline.metrics import closure_hit_rate, correlation, mouth_opening, silence_motion, silences
    from vdub_studio.synthesis.timeline import map_to_target

    tname, dname, script = PAIRS[name]
    target, dubber = testdata / "video" / tname, testdata / "video" / dname
    proj, res, renderer = _analysed_project(work / f"{name}.vdub", target, dubber, script, progress.sub(0, 0.3))
    try:
        st = _render_and_retrack(proj, res, renderer, progress.sub(0.3, 0.6, "rendering + re-tracking"))
    finally:
        renderer.close()
    info_t, info_d = probe(target), probe(dubber)
    fps = float(info_t.fps)
    motion = res["motion"]
    events = motion.events
    open_comp = mouth_opening(st["retracked"])
    open_orig = mouth_opening(res["target_track"])
    open_dub, _ = map_to_target(mouth_opening(res["dubber_track"])[:, None], dubber_fps=float(info_d.fps),
                                target_fps=fps, n_target=len(open_orig), offset_s=motion.offset_s, policy="hold")
    open_dub = open_dub[:, 0]
    hit, _ = closure_hit_rate(open_comp, events, fps)
    hit0, _ = closure_hit_rate(open_orig, events, fps)
    audio, rate = read_audio(proj.dub_audio_path(), rate=16000)
    quiet = [(s + motion.offset_s, e + motion.offset_s) for s, e in silences(audio, rate)]

    # self-reenactment: the actor as its own dubber
    proj_s, res_s, renderer_s = _analysed_project(work / f"{name}-self.vdub", target, target, script,
                                                  progress.sub(0.6, 0.8, "self-reenactment"))
    try:
        st_s = _render_and_retrack(proj_s, res_s, renderer_s, progress.sub(0.8, 1.0, "self-reenactment render"))
    finally:
        renderer_s.close()
    finite = [p for p in st_s["psnr_sq"] if np.isfinite(p)]
    return {
        "target": tname, "dubber": dname, "script": bool(script),
        "bilabial_events": sum(e.kind.value == "bilabial" for e in events),
        "closure_hit_rate": hit, "closure_hit_rate_untouched": hit0,
        "open_corr": correlation(open_comp, open_dub), "open_corr_untouched": correlation(open_orig, open_dub),
        "silences": len(quiet),
        "silence_motion": silence_motion(open_comp, quiet, fps),
        "silence_motion_untouched": silence_motion(open_orig, quiet, fps),
        "self_reenactment_psnr": float(np.mean(finite)) if finite else float("inf"),
        "outside_mask_identical": bool(st["identical"] and st_s["identical"]),
        "region_below_eyes": bool(st["below_eyes"]),
        "changed_frames": st["changed_frames"], "frames": len(open_orig),
        "retracked_valid_fraction": float(st["retracked"].valid_fraction),
        "flicker_ratio": st["flicker_ratio"],
        "dubber_offset_s": motion.offset_s,
        "r2_lips_target": float(motion.target_model.r2_lips),
    }


def run(*, testdata: Path, progress: Progress | None = None, pairs=tuple(PAIRS)) -> dict:
    """Run the quality benchmark; return one object per pair (see the module docstring)."""
    progress = progress or null_progress()
    out: dict = {"benchmark": "quality"}
    with tempfile.TemporaryDirectory(prefix="vdub-quality-") as tmp:
        for k, name in enumerate(pairs):
            out[name] = _pair_figures(Path(testdata), name, Path(tmp),
                                      progress.sub(k / len(pairs), (k + 1) / len(pairs), name))
    return out
