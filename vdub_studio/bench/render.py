"""``render`` benchmark: render + encode throughput of a dubbed shot against a plain ffmpeg transcode.

For each pair, side by side in one run (best of ``repeats`` each):

ours
    the real pipeline's export: :func:`~vdub_studio.pipeline.dub.render_project`
    with the project's :class:`~vdub_studio.pipeline.appearance.ShotRenderer`
    (decode, synthesised mouth with retrieved detail and interior, jaw warp,
    composite, libx264 ``crf 18`` ``preset medium`` yuv420p, AAC dub audio). The
    analysis and the appearance estimate are done before the timing (they are
    stages of their own, cached in the project).
ffmpeg
    ``ffmpeg -threads T -i CLIP -c:v libx264 -crf 18 -preset medium -pix_fmt yuv420p
    -c:a aac OUT.mp4`` (its ``-benchmark`` real time).

``throughput_ratio_vs_ffmpeg`` is our frames/s over ffmpeg's (geometric mean over
the pairs; > 1 would be faster than ffmpeg). ``cpu_ratio_vs_ffmpeg`` is ffmpeg's CPU
time per frame over ours (user + system, all threads of the process; same
orientation): on a machine shared with other jobs it varies much less than the
wall-clock ratio, and it bounds that ratio when both cores are busy. Peak memory is the ``ru_maxrss`` of
fresh subprocesses running ``vdub-studio dub`` end to end on the shot
(``peak_rss_mb_1x``) and on the same shot looped to ten times its length
(``peak_rss_mb_10x``): frames are streamed, so the two must be close.
"""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from vdub_studio.core.errors import MediaError
from vdub_studio.core.progress import Progress, null_progress

PAIRS = (
    ("grid_bbaf2n.mpg", "grid_pwij3p.mpg", "place white in j three please"),
    ("sadtalker_WDA_KatieHill_000.mp4", "sadtalker_WDA_AlexandriaOcasioCortez_000.mp4", None),
)


def _ffmpeg(clip: Path, out: Path, threads: int) -> tuple[float, float]:
    """``(wall, cpu)`` seconds of ffmpeg's transcode (its ``-benchmark`` real and user + system time)."""
    from vdub_studio.bench.io import _ffmpeg_seconds

    return _ffmpeg_seconds(["-threads", str(threads), "-i", str(clip), "-c:v", "libx264", "-crf", "18",
                            "-preset", "medium", "-pix_fmt", "yuv420p", "-threads", str(threads),
                            "-c:a", "aac", "-y", str(out)])


def looped_clip(clip: Path, out: Path, loops: int) -> Path:
    """Write ``clip`` repeated ``loops`` times (video and audio) to ``out``, losslessly enough for tracking."""
    from vdub_studio.media import VideoWriter, iter_frames, probe, read_audio
    import numpy as np

    info = probe(clip)
    w, h = info.display_size
    audio, rate = read_audio(clip, rate=None, mono=False)
    with VideoWriter(out, fps=info.fps, width=w, height=h, crf=12, audio=(np.concatenate([audio] * loops), rate)) as wr:
        for _ in range(loops):
            for _, rgb in iter_frames(clip):
                wr.write(rgb)
    return out


_RSS_CHILD = """
import json, resource, sys
from vdub_studio.cli.main import main
code = main(["dub", sys.argv[1], sys.argv[2], "-o", sys.argv[3], "--quiet"])
print(json.dumps({"code": code, "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0}))
"""


def _peak_rss(target: Path, dubber: Path, out: Path) -> float:
    proc = subprocess.run([sys.executable, "-c", _RSS_CHILD, str(target), str(dubber), str(out)],
                          capture_output=True, text=True)
    lines = proc.stdout.strip().splitlines()
    if proc.returncode != 0 or not lines:
        tail = (proc.stderr.strip().splitlines() or ["?"])[-1]
        raise MediaError(f"the render benchmark's memory run failed: {tail}")
    res = json.loads(lines[-1])
    if res["code"] != 0:
        raise MediaError(f"the render benchmark's memory run exited with {res['code']}")
    return float(res["peak_rss_mb"])


def run(*, testdata: Path, progress: Progress | None = None, threads: int = 2, repeats: int = 2,
        pairs=PAIRS, memory: bool = True) -> dict:
    """Measure render + encode throughput against ffmpeg, and peak memory against shot length.

    Returns
    -------
    dict
        ``throughput_ratio_vs_ffmpeg``, ``cpu_ratio_vs_ffmpeg``, ``peak_rss_mb_1x``, ``peak_rss_mb_10x``,
        and per pair ``frames``, ``fps_ours``, ``fps_ffmpeg``, ``ratio``, ``cpu_ms_per_frame_ours``,
        ``cpu_ms_per_frame_ffmpeg``, ``cpu_ratio``, ``render_only_ms_per_frame``.
    """
    from vdub_studio.core.project import Project
    from vdub_studio.media import iter_frames
    from vdub_studio.pipeline.dub import analyse, build_renderer, render_project

    progress = progress or null_progress()
    if shutil.which("ffmpeg") is None:
        raise MediaError("ffmpeg is not on PATH; the render benchmark needs it as its baseline.")
    video = Path(testdata) / "video"
    pairs = [p for p in pairs if (video / p[0]).is_file() and (video / p[1]).is_file()]
    if not pairs:
        raise MediaError(f"No test pair found under {video}.")
    per_pair: dict = {}
    steps = len(pairs) * (2 * repeats + 2) + (2 if memory else 0)
    done = 0
    with tempfile.TemporaryDirectory(prefix="vdub-bench-render-") as tmp:
        tmp = Path(tmp)
        for target, dubber, script in pairs:
            proj = Project.create(tmp / f"{Path(target).stem}.vdub", video / target, video / dubber, script=script)
            res = analyse(proj)
            renderer = build_renderer(proj, target=res["target_track"], motion=res["motion"])
            done += 1
            progress.update(done, steps, f"{target}: analysed")
            ours, ff, ours_cpu, ff_cpu, n = [], [], [], [], 0
            try:
                for _ in range(repeats):
                    t0, c0 = time.perf_counter(), time.process_time()
                    n = render_project(proj, tmp / "ours.mp4", renderer=renderer)
                    ours.append(time.perf_counter() - t0)
                    ours_cpu.append(time.process_time() - c0)
                    wall, cpu = _ffmpeg(video / target, tmp / "ffmpeg.mp4", threads)
                    ff.append(wall)
                    ff_cpu.append(cpu)
                    done += 2
                    progress.update(done, steps, f"{target}: render + encode vs ffmpeg")
                t0 = time.perf_counter()
                m = 0
                for t, rgb in iter_frames(proj.target_path()):
                    renderer.render(t, rgb)
                    m += 1
                render_ms = (time.perf_counter() - t0) / max(m, 1) * 1e3
            finally:
                renderer.close()
            done += 1
            fps_ours, fps_ff = n / min(ours), n / min(ff)
            per_pair[target] = {"dubber": dubber, "frames": n, "fps_ours": fps_ours, "fps_ffmpeg": fps_ff,
                                "ratio": fps_ours / fps_ff, "cpu_ms_per_frame_ours": min(ours_cpu) / n * 1e3,
                                "cpu_ms_per_frame_ffmpeg": min(ff_cpu) / n * 1e3,
                                "cpu_ratio": min(ff_cpu) / min(ours_cpu), "render_only_ms_per_frame": render_ms,
                                "changed_frames": int(res["motion"].enforcement.beta.shape[0])}
        ratios = [c["ratio"] for c in per_pair.values()]
        cpu_ratios = [c["cpu_ratio"] for c in per_pair.values()]
        result = {
            "throughput_ratio_vs_ffmpeg": float(math.exp(sum(map(math.log, ratios)) / len(ratios))),
            # CPU seconds per frame, ffmpeg's over ours: less sensitive to other jobs than the wall-clock ratio
            "cpu_ratio_vs_ffmpeg": float(math.exp(sum(map(math.log, cpu_ratios)) / len(cpu_ratios))),
            "pairs": per_pair, "threads": threads,
            "method": "ours: render_project (decode -> ShotRenderer -> libx264 crf 18 medium + AAC); "
                      "ffmpeg: same encoder settings, -benchmark rtime; best of repeats",
        }
        if memory:
            target, dubber, _ = pairs[-1]
            one = _peak_rss(video / target, video / dubber, tmp / "m1.mp4")
            progress.update(done + 1, steps, "memory 1x")
            long = looped_clip(video / target, tmp / "looped.mp4", 10)
            ten = _peak_rss(long, video / dubber, tmp / "m10.mp4")
            progress.update(done + 2, steps, "memory 10x")
            result.update(peak_rss_mb_1x=one, peak_rss_mb_10x=ten, memory_clip=target,
                          memory_growth_ratio=ten / one)
    return result
