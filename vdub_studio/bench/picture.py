"""``picture`` benchmark: production-sized pictures, timed against a plain ffmpeg transcode.

The test clips are 512 x 512 at most; delivery masters are 1080p or UHD. This
benchmark makes a 1080p shot from the shared 512 x 512 clip (scaled to
700 x 700 and placed in a black 1920 x 1080 frame, ``ffmpeg`` ``libx264`` crf 12)
and measures, side by side in one run (alternating, best of ``repeats``):

``render_ratio_vs_ffmpeg_1080p``
    Wall time of :func:`~vdub_studio.pipeline.dub.render_project` of the analysed
    project (decode, synthesised mouth, encode: libx264 crf 18 preset medium
    yuv420p, AAC) over that of ``ffmpeg -i SHOT -c:v libx264 -crf 18 -preset
    medium -pix_fmt yuv420p -c:a aac`` (its ``-benchmark`` real time). Aim: at
    most 1.15 (the mouth is a small part of the frame).
``dub_ratio_vs_ffmpeg_1080p``
    Wall time of the whole ``vdub-studio dub SHOT DUBBER -o OUT.mp4`` in a fresh
    process (tracking, analysis, appearance, render) over the same ffmpeg
    transcode. Aim: at most 1.5.
``tracking_fps_512``, ``tracking_fps_2160p``, ``tracking_ratio_2160p``
    The capture stage's tracker on the 512 x 512 clip and on the clip at 1080p
    and 2160p (decoding timed apart, and reported as ``track_clip_fps_*``);
    see :mod:`vdub_studio.bench.picture_tracking`. Aim: the ratio at least 0.8.

``retrieval_s_15000``, ``retrieval_peak_mb_15000``, ``peak_rss_mb_10s``, ``peak_rss_mb_10min``
    Only with ``bench picture --long`` (about half an hour more): the 10-minute
    shot's figures of :mod:`vdub_studio.bench.picture_long` (``bench long-shot``).

CPU figures (``*_cpu_ratio_*``, user + system of the process or child over
ffmpeg's) are reported beside the wall-clock ratios: on a machine shared with
other jobs they vary less.

The first render after the analysis reads the retrieved frames in a forward
pass beside the export and keeps what it takes from them in the project's
cache; a re-render reads none (docs/architecture.md, "Rendering an export").
Both are reported: ``render_first_s`` (and its CPU) is the first run,
``render_s`` the best of all, ``render_runs_s`` every run.

``--only PARTS`` (comma-separated :data:`PARTS`) runs some parts: ``tracking``,
``render`` (the analysis and the render against ffmpeg), ``dub``; by default all three.
"""

from __future__ import annotations

import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from vdub_studio.bench.placed import DUBBER, TARGET, make_placed_clip
from vdub_studio.core.errors import MediaError
from vdub_studio.core.progress import Progress, null_progress

#: The parts ``run(only=...)`` (``bench picture --only PART``) can run alone.
PARTS = ("tracking", "render", "dub")


def _ffmpeg(clip: Path, out: Path, threads: int) -> tuple[float, float]:
    from vdub_studio.bench.render import _ffmpeg as transcode

    return transcode(clip, out, threads)


def _children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _dub_subprocess(target: Path, dubber: Path, out: Path) -> tuple[float, float]:
    """``(wall, cpu)`` seconds of ``vdub-studio dub`` end to end in a fresh process."""
    env = dict(os.environ)
    c0, t0 = _children_cpu(), time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "vdub_studio", "dub", str(target), str(dubber), "-o", str(out),
                           "--quiet"], capture_output=True, text=True, env=env)
    wall, cpu = time.perf_counter() - t0, _children_cpu() - c0
    if proc.returncode != 0:
        tail = (proc.stderr.strip().splitlines() or ["?"])[-1]
        raise MediaError(f"the picture benchmark's dub run failed: {tail}")
    return wall, cpu


def run(*, testdata: Path, progress: Progress | None = None, threads: int = 2, repeats: int = 2,
        dub: bool = True, only: str | tuple[str, ...] | None = None, long: bool = False) -> dict:
    """Measure the 1080p render and dub against ffmpeg, and tracking at 512 x 512, 1080p and 2160p.

    Parameters
    ----------
    only : str or tuple of str, optional
        Some of :data:`PARTS`: run those parts alone (``dub=False`` leaves the dub out too).
    long : bool
        ``bench picture --long``: add the 10-minute shot's figures of
        :mod:`vdub_studio.bench.picture_long` (``retrieval_s_15000``, ``peak_rss_mb_10min``, ...).

    Returns
    -------
    dict
        See the module docstring; also the per-side seconds (``*_s``), frames and the machine's load.
    """
    picked = None if only is None else ((only,) if isinstance(only, str) else tuple(only))
    if picked is not None and (not picked or any(p not in PARTS for p in picked)):
        raise ValueError(f"only must name some of {', '.join(PARTS)}, got {only!r}")
    todo = set(PARTS if picked is None else picked)
    if not dub:
        todo.discard("dub")
    progress = progress or null_progress()
    if shutil.which("ffmpeg") is None:
        raise MediaError("ffmpeg is not on PATH; the picture benchmark needs it as its baseline.")
    video = Path(testdata) / "video"
    target, dubber = video / TARGET, video / DUBBER
    for p in (target, dubber):
        if not p.is_file():
            raise MediaError(f"The picture benchmark needs {p}.")
    load0 = os.getloadavg()
    out: dict = {"benchmark": "picture", "threads": threads}
    if picked is not None:
        out["only"] = ",".join(picked)
    with tempfile.TemporaryDirectory(prefix="vdub-bench-picture-") as tmp:
        tmp = Path(tmp)
        shot = make_placed_clip(target, tmp / "shot1080.mp4")
        progress.update(0.05, message="1080p shot made")
        if "tracking" in todo:
            from vdub_studio.bench import picture_tracking

            shot2160 = make_placed_clip(target, tmp / "shot2160.mp4", side=picture_tracking.PLACED_2160P,
                                        frame=picture_tracking.FRAME_2160P)
            out.update(picture_tracking.run(target, shot, shot2160, whole_frame=True))
            shot2160.unlink()
            progress.update(0.15, message="tracking measured")
        if "render" in todo:
            out.update(_render_side_by_side(shot, dubber, tmp, threads, repeats,
                                            progress.sub(0.15, 0.7, "render vs ffmpeg")))
        if "dub" in todo:
            dubs, dubs_cpu, ff2, ff2_cpu = [], [], [], []
            for k in range(repeats):
                wall, cpu = _dub_subprocess(shot, dubber, tmp / f"dub{k}.mp4")
                dubs.append(wall)
                dubs_cpu.append(cpu)
                wall, cpu = _ffmpeg(shot, tmp / "ffmpeg.mp4", threads)
                ff2.append(wall)
                ff2_cpu.append(cpu)
                progress.update(0.7 + 0.3 * (k + 1) / repeats, message="dub vs ffmpeg")
            out.update(dub_s=min(dubs), dub_cpu_s=min(dubs_cpu), ffmpeg_dub_side_s=min(ff2),
                       dub_ratio_vs_ffmpeg_1080p=min(dubs) / min(ff2),
                       dub_cpu_ratio_vs_ffmpeg_1080p=min(dubs_cpu) / min(ff2_cpu))
    if long:
        from vdub_studio.bench import picture_long

        out.update({k: v for k, v in picture_long.run(testdata=testdata).items() if k != "benchmark"})
    out["load_average_before_after"] = [round(load0[0], 2), round(os.getloadavg()[0], 2)]
    out["method"] = ("1080p: the 512x512 clip scaled to 700x700 in a black 1920x1080 frame; ours: render_project / "
                     "`vdub-studio dub` subprocess; ffmpeg: libx264 crf 18 medium yuv420p + aac, -benchmark rtime; "
                     "alternating, best of repeats")
    return out


def _render_side_by_side(shot: Path, dubber: Path, tmp: Path, threads: int, repeats: int, progress: Progress) -> dict:
    """``render_project`` of the analysed shot and the ffmpeg transcode, alternating (the render figures)."""
    from vdub_studio.core.project import Project
    from vdub_studio.pipeline.dub import analyse, build_renderer, render_project

    proj = Project.create(tmp / "shot.vdub", shot, dubber)
    res = analyse(proj)
    renderer = build_renderer(proj, target=res["target_track"], motion=res["motion"])
    progress.update(0.3, message="analysed")
    ours, ours_cpu, ff, ff_cpu, n = [], [], [], [], 0
    try:
        for k in range(repeats):
            renderer.drop_prepared()   # what the first run kept in the project's cache stays there
            t0, c0 = time.perf_counter(), time.process_time()
            n = render_project(proj, tmp / "ours.mp4", renderer=renderer)
            ours.append(time.perf_counter() - t0)
            ours_cpu.append(time.process_time() - c0)
            wall, cpu = _ffmpeg(shot, tmp / "ffmpeg.mp4", threads)
            ff.append(wall)
            ff_cpu.append(cpu)
            progress.update(0.3 + 0.7 * (k + 1) / repeats, message="render vs ffmpeg")
    finally:
        renderer.close()
    return dict(frames=n, render_s=min(ours), ffmpeg_s=min(ff), render_cpu_s=min(ours_cpu),
                ffmpeg_cpu_s=min(ff_cpu), render_ratio_vs_ffmpeg_1080p=min(ours) / min(ff),
                render_cpu_ratio_vs_ffmpeg_1080p=min(ours_cpu) / min(ff_cpu),
                render_first_s=ours[0], render_first_cpu_s=ours_cpu[0],
                render_runs_s=[round(v, 3) for v in ours], ffmpeg_runs_s=[round(v, 3) for v in ff])
