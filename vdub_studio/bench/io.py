"""``io`` benchmark: decode and encode throughput of :mod:`vdub_studio.media` against ffmpeg.

For every test clip, side by side in one run (the two sides alternate, best of
``repeats`` each):

decode
    ours: :func:`~vdub_studio.media.iter_frames` over every frame (packed RGB arrays);
    ffmpeg: ``ffmpeg -threads T -i CLIP -map 0:v:0 -f null -``. Also reported, as
    ``decode_ratio_rgb``: ffmpeg converting to RGB as we do (``-pix_fmt rgb24``).
encode
    ours: :func:`~vdub_studio.media.transcode_passthrough` to MP4 (decode, RGB,
    libx264 ``crf 18`` ``preset medium`` yuv420p, AAC audio);
    ffmpeg: ``ffmpeg -threads T -i CLIP -c:v libx264 -crf 18 -preset medium
    -pix_fmt yuv420p -threads T -c:a aac OUT.mp4``.

Both sides use the same number of codec threads ``T`` (``threads``, default 2: ffmpeg's
``-threads`` as an input option for the decoder and an output option for the encoder;
PyAV's ``codec_context.thread_count`` on our side). ffmpeg's time is the ``rtime`` its
``-benchmark`` flag prints, which leaves out process start-up and the opening and probing
of the input; our time includes all of that (probe cache cleared), so the ratios lean
against us. A ratio is our throughput divided by ffmpeg's (> 1: faster than ffmpeg); the
overall ``decode_ratio`` / ``encode_ratio`` are geometric means over the clips. On a busy
machine wall times are noisy; ``*_ratio_cpu`` compare CPU seconds (all threads) instead,
which other processes disturb much less. Note that
PyAV bundles its own FFmpeg libraries, which may be another version than the ``ffmpeg``
command (both versions are reported).
"""

from __future__ import annotations

import math
import re
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import av

from vdub_studio.core.errors import MediaError
from vdub_studio.bench import CLIPS
from vdub_studio.core.progress import Progress, null_progress
from vdub_studio.media import iter_frames, probe, transcode_passthrough
from vdub_studio.media.probe import clear_probe_cache

_BENCH = re.compile(r"bench: utime=([\d.]+)s stime=([\d.]+)s rtime=([\d.]+)s")


def _ffmpeg_seconds(args: list[str]) -> tuple[float, float]:
    """Run ffmpeg with ``-benchmark``; return its transcode ``(wall, cpu)`` seconds."""
    cmd = ["ffmpeg", "-nostdin", "-hide_banner", "-loglevel", "info", "-benchmark", *args]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        tail = proc.stderr.strip().splitlines()[-1:] or ["?"]
        raise MediaError(f"ffmpeg failed on the io benchmark: {tail[0]}")
    found = _BENCH.findall(proc.stderr)
    if not found:
        raise MediaError("ffmpeg printed no -benchmark timing; cannot compare against it.")
    user, system, real = (float(x) for x in found[-1])
    return real, user + system


def _ours_decode(clip: Path, threads: int) -> tuple[float, float]:
    clear_probe_cache()
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in iter_frames(clip, threads=threads):
        pass
    return time.perf_counter() - t0, time.process_time() - c0


def _ours_encode(clip: Path, out: Path, threads: int) -> tuple[float, float]:
    clear_probe_cache()
    t0, c0 = time.perf_counter(), time.process_time()
    transcode_passthrough(clip, out, crf=18, preset="medium", threads=threads)
    return time.perf_counter() - t0, time.process_time() - c0


def _ffmpeg_version() -> str:
    out = subprocess.run(["ffmpeg", "-version"], capture_output=True, text=True, check=True).stdout
    first = out.splitlines()[0] if out else ""
    m = re.match(r"ffmpeg version (\S+)", first)
    return m.group(1) if m else first


def _gmean(values: list[float]) -> float:
    return float(math.exp(sum(math.log(v) for v in values) / len(values))) if values else float("nan")


def run(
    *,
    testdata: Path,
    progress: Progress | None = None,
    threads: int = 2,
    repeats: int = 5,
    encode_repeats: int = 3,
    clips: tuple[str, ...] = CLIPS,
) -> dict:
    """Measure decode and encode throughput against ffmpeg on the test clips.

    Parameters
    ----------
    testdata : Path
        The test material folder (clips under ``video/``).
    progress : Progress, optional
        Updated after every measurement.
    threads : int
        Codec threads for both sides.
    repeats, encode_repeats : int
        Runs per side for decoding and encoding; the fastest counts.
    clips : tuple of str
        File names under ``testdata / "video"``; missing ones are skipped.

    Returns
    -------
    dict
        ``decode_ratio``, ``decode_ratio_rgb``, ``encode_ratio`` (ours / ffmpeg
        throughput, geometric mean over clips), ``decode_ratio_cpu`` and
        ``encode_ratio_cpu`` (the same by CPU time), ``clips`` (per-clip frames/s of both
        sides and ratios), ``threads``, ``repeats``, ``ffmpeg_version``,
        ``pyav_version``, ``pyav_ffmpeg_version`` and ``method``.

    Raises
    ------
    MediaError
        If ``ffmpeg`` is not installed or no clip is found.
    """
    progress = progress or null_progress()
    if shutil.which("ffmpeg") is None:
        raise MediaError("ffmpeg is not on PATH; the io benchmark needs it as its baseline.")
    paths = [testdata / "video" / c for c in clips if (testdata / "video" / c).is_file()]
    if not paths:
        raise MediaError(f"No test clip found under {testdata / 'video'}.")
    t = str(int(threads))
    steps = len(paths) * (3 * repeats + 2 * encode_repeats)
    done = 0
    per_clip: dict[str, dict] = {}
    with tempfile.TemporaryDirectory(prefix="vdub-bench-io-") as tmp:
        tmpdir = Path(tmp)
        for clip in paths:
            n = probe(clip).timeline_frames
            dec = {"ours": [], "ffmpeg": [], "ffmpeg_rgb": []}
            for _ in range(repeats):
                dec["ours"].append(_ours_decode(clip, int(threads)))
                dec["ffmpeg"].append(_ffmpeg_seconds(["-threads", t, "-i", str(clip), "-map", "0:v:0", "-f", "null", "-"]))
                dec["ffmpeg_rgb"].append(
                    _ffmpeg_seconds(["-threads", t, "-i", str(clip), "-map", "0:v:0", "-pix_fmt", "rgb24", "-f", "null", "-"])
                )
                done += 3
                progress.update(done, steps, f"decode {clip.name}")
            enc = {"ours": [], "ffmpeg": []}
            for _ in range(encode_repeats):
                enc["ours"].append(_ours_encode(clip, tmpdir / "ours.mp4", int(threads)))
                enc["ffmpeg"].append(
                    _ffmpeg_seconds([
                        "-threads", t, "-i", str(clip), "-map", "0:v:0", "-map", "0:a:0?",
                        "-c:v", "libx264", "-crf", "18", "-preset", "medium", "-pix_fmt", "yuv420p",
                        "-threads", t, "-c:a", "aac", "-y", str(tmpdir / "ffmpeg.mp4"),
                    ])
                )
                done += 2
                progress.update(done, steps, f"encode {clip.name}")
            # fastest run per side, by wall time and (separately) by CPU time
            wall = {f"decode_{k}": n / min(w for w, _ in v) for k, v in dec.items()}
            wall |= {f"encode_{k}": n / min(w for w, _ in v) for k, v in enc.items()}
            cpu = {f"decode_{k}": n / max(min(c for _, c in v), 1e-6) for k, v in dec.items()}
            cpu |= {f"encode_{k}": n / max(min(c for _, c in v), 1e-6) for k, v in enc.items()}
            per_clip[clip.name] = {
                "frames": n,
                "decode_fps": round(wall["decode_ours"], 1),
                "ffmpeg_decode_fps": round(wall["decode_ffmpeg"], 1),
                "ffmpeg_decode_rgb_fps": round(wall["decode_ffmpeg_rgb"], 1),
                "decode_ratio": round(wall["decode_ours"] / wall["decode_ffmpeg"], 3),
                "decode_ratio_rgb": round(wall["decode_ours"] / wall["decode_ffmpeg_rgb"], 3),
                "decode_ratio_cpu": round(cpu["decode_ours"] / cpu["decode_ffmpeg"], 3),
                "encode_fps": round(wall["encode_ours"], 1),
                "ffmpeg_encode_fps": round(wall["encode_ffmpeg"], 1),
                "encode_ratio": round(wall["encode_ours"] / wall["encode_ffmpeg"], 3),
                "encode_ratio_cpu": round(cpu["encode_ours"] / cpu["encode_ffmpeg"], 3),
            }
    return {
        "decode_ratio": round(_gmean([c["decode_ratio"] for c in per_clip.values()]), 3),
        "decode_ratio_rgb": round(_gmean([c["decode_ratio_rgb"] for c in per_clip.values()]), 3),
        "encode_ratio": round(_gmean([c["encode_ratio"] for c in per_clip.values()]), 3),
        "decode_ratio_cpu": round(_gmean([c["decode_ratio_cpu"] for c in per_clip.values()]), 3),
        "encode_ratio_cpu": round(_gmean([c["encode_ratio_cpu"] for c in per_clip.values()]), 3),
        "clips": per_clip,
        "threads": int(threads),
        "repeats": {"decode": int(repeats), "encode": int(encode_repeats)},
        "ffmpeg_version": _ffmpeg_version(),
        "pyav_version": av.__version__,
        "pyav_ffmpeg_version": str(getattr(av, "ffmpeg_version_info", "")),
        "method": (
            "best of N, sides alternating; ffmpeg time = its -benchmark rtime (cpu: utime+stime), "
            "ours = wall (cpu: process time) including open and probe; same codec thread count both sides"
        ),
    }
