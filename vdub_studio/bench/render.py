"""``render`` benchmark: render + encode throughput of a shot against a plain ffmpeg transcode.

For each clip, side by side in one run (best of ``repeats`` each):

ours
    decode (:func:`~vdub_studio.media.iter_frames`) -> :func:`~vdub_studio.render.shot.render_shot`
    on every frame -> :class:`~vdub_studio.media.VideoWriter` (libx264 ``crf 18``
    ``preset medium``, yuv420p). The mouth is driven by the actor's own geometry
    with the jaw lowered by ``jaw_drop_cm`` (so the jaw warp and the whole
    renderer run on every frame). The appearance estimate is an analysis stage
    done once per shot; its time is reported apart (``appearance_seconds``).
ffmpeg
    ``ffmpeg -threads T -i CLIP -an -c:v libx264 -crf 18 -preset medium -pix_fmt yuv420p``.

``throughput_ratio_vs_ffmpeg`` is our frames/s over ffmpeg's (geometric mean over
the clips; aim >= 0.5). Peak memory is measured in fresh subprocesses (their own
``ru_maxrss``) rendering the shot once (``peak_rss_mb_1x``) and looped to ten
times its length (``peak_rss_mb_10x``): streaming means the two are close.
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

import numpy as np

from vdub_studio.core.errors import MediaError
from vdub_studio.core.progress import Progress, null_progress

CLIPS = ("grid_bbaf2n.mpg", "sadtalker_WDA_KatieHill_000.mp4")


def _driven_geometry(track, jaw_drop_cm: float) -> np.ndarray:
    """The actor's own canonical mesh with everything below the mouth lowered."""
    x = np.array(track.canonical, dtype=np.float32, copy=True)
    mouth_y = x[:, 14:15, 1]
    below = np.clip((mouth_y - x[:, :, 1]) / 2.0, 0.0, 1.0)  # ramps in over 2 cm below the lower lip
    x[:, :, 1] -= jaw_drop_cm * below
    return x


def _prepare(clip: Path, jaw_drop_cm: float):
    from vdub_studio.capture import canonical_mesh, track_clip
    from vdub_studio.media import iter_frames
    from vdub_studio.render.shot import estimate_appearance

    track = track_clip(clip)
    mesh = canonical_mesh()
    t0 = time.perf_counter()
    app = estimate_appearance(lambda: iter_frames(clip), track, uv=mesh.uv, triangles=mesh.triangles,
                              rest_vertices=mesh.vertices)
    return track, app, _driven_geometry(track, jaw_drop_cm), time.perf_counter() - t0


def _looped(clip: Path, loops: int):
    from vdub_studio.media import iter_frames

    t = 0
    for _ in range(loops):
        for _, rgb in iter_frames(clip):
            yield t, rgb
            t += 1


def render_to(clip: Path, out: Path, track, app, synth, *, loops: int = 1, threads: int = 2) -> int:
    """Render ``clip`` (looped ``loops`` times) to ``out``; return the frame count."""
    from vdub_studio.media import VideoWriter, probe
    from vdub_studio.render.shot import render_shot

    info = probe(clip)
    w, h = info.display_size
    f = track.n_frames

    n = 0
    frames = ((t % f, rgb) for t, rgb in _looped(clip, loops))  # a looped shot reuses the track
    with VideoWriter(out, fps=info.fps, width=w, height=h, format="mp4", crf=18, preset="medium",
                     threads=threads) as writer:
        for _, frame in render_shot(frames, track, synth, app):
            writer.write(frame)
            n += 1
    return n


def _ffmpeg(clip: Path, out: Path, threads: int) -> float:
    from vdub_studio.bench.io import _ffmpeg_seconds

    wall, _ = _ffmpeg_seconds(["-threads", str(threads), "-i", str(clip), "-an", "-c:v", "libx264", "-crf", "18",
                               "-preset", "medium", "-pix_fmt", "yuv420p", "-threads", str(threads), "-y", str(out)])
    return wall


_RSS_CHILD = """
import json, resource, sys, tempfile
from pathlib import Path
from vdub_studio.bench.render import _prepare, render_to
clip, loops, drop = Path(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3])
track, app, synth, _ = _prepare(clip, drop)
with tempfile.TemporaryDirectory() as d:
    n = render_to(clip, Path(d) / "out.mp4", track, app, synth, loops=loops)
print(json.dumps({"frames": n, "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0}))
"""


def _peak_rss(clip: Path, loops: int, drop: float) -> dict:
    proc = subprocess.run([sys.executable, "-c", _RSS_CHILD, str(clip), str(loops), str(drop)],
                          capture_output=True, text=True)
    if proc.returncode != 0:
        tail = (proc.stderr.strip().splitlines() or ["?"])[-1]
        raise MediaError(f"the render benchmark's memory run failed: {tail}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def run(*, testdata: Path, progress: Progress | None = None, threads: int = 2, repeats: int = 2,
        clips: tuple[str, ...] = CLIPS, jaw_drop_cm: float = 0.5, memory: bool = True) -> dict:
    """Measure render + encode throughput against ffmpeg, and peak memory.

    Parameters
    ----------
    testdata : Path
        The test material folder (clips under ``video/``).
    progress : Progress, optional
    threads : int
        Encoder threads for both sides.
    repeats : int
        Runs per side; the fastest counts.
    clips : tuple of str
        Clip names under ``testdata / "video"``; missing ones are skipped.
    jaw_drop_cm : float
        How far the driven jaw is lowered.
    memory : bool
        Also measure peak RSS for the shot once and looped ten times (the last clip).

    Returns
    -------
    dict
        ``throughput_ratio_vs_ffmpeg``, ``peak_rss_mb_1x``, ``peak_rss_mb_10x``,
        ``clips`` (per clip: frames, our and ffmpeg's frames/s, ratio, appearance
        seconds, render-only ms per frame), ``threads``, ``method``.
    """
    progress = progress or null_progress()
    if shutil.which("ffmpeg") is None:
        raise MediaError("ffmpeg is not on PATH; the render benchmark needs it as its baseline.")
    paths = [testdata / "video" / c for c in clips if (testdata / "video" / c).is_file()]
    if not paths:
        raise MediaError(f"No test clip found under {testdata / 'video'}.")
    from vdub_studio.media import iter_frames
    from vdub_studio.render.shot import render_shot

    per_clip = {}
    steps = len(paths) * (2 * repeats + 2) + (2 if memory else 0)
    done = 0
    with tempfile.TemporaryDirectory(prefix="vdub-bench-render-") as tmp:
        out = Path(tmp) / "out.mp4"
        for clip in paths:
            track, app, synth, app_s = _prepare(clip, jaw_drop_cm)
            done += 1
            progress.update(done, steps, f"{clip.name}: appearance")
            ours, ff = [], []
            n = 0
            for _ in range(repeats):
                t0 = time.perf_counter()
                n = render_to(clip, out, track, app, synth, threads=threads)
                ours.append(time.perf_counter() - t0)
                done += 1
                progress.update(done, steps, f"{clip.name}: render + encode")
                ff.append(_ffmpeg(clip, out, threads))
                done += 1
                progress.update(done, steps, f"{clip.name}: ffmpeg")
            frames = list(iter_frames(clip))
            t0 = time.perf_counter()
            for _ in render_shot(iter(frames), track, synth, app):
                pass
            render_ms = (time.perf_counter() - t0) / max(len(frames), 1) * 1e3
            del frames
            done += 1
            progress.update(done, steps, f"{clip.name}: render only")
            fps_ours, fps_ff = n / min(ours), n / min(ff)
            per_clip[clip.name] = {
                "frames": n, "fps_ours": fps_ours, "fps_ffmpeg": fps_ff, "ratio": fps_ours / fps_ff,
                "appearance_seconds": app_s, "render_only_ms_per_frame": render_ms,
            }
    ratios = [c["ratio"] for c in per_clip.values()]
    result = {
        "throughput_ratio_vs_ffmpeg": float(math.exp(sum(map(math.log, ratios)) / len(ratios))),
        "clips": per_clip,
        "threads": threads,
        "method": "ours: decode -> render_shot (own geometry, jaw lowered) -> libx264 crf 18 medium; "
                  "ffmpeg: same encoder settings, -benchmark rtime; best of repeats",
    }
    if memory:
        one = _peak_rss(paths[-1], 1, jaw_drop_cm)
        progress.update(done + 1, steps, "memory 1x")
        ten = _peak_rss(paths[-1], 10, jaw_drop_cm)
        progress.update(done + 2, steps, "memory 10x")
        result.update(peak_rss_mb_1x=one["peak_rss_mb"], peak_rss_mb_10x=ten["peak_rss_mb"],
                      memory_clip=paths[-1].name, memory_frames=[one["frames"], ten["frames"]])
    return result
