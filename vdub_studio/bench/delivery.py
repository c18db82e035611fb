"""``delivery`` benchmark: writing a whole reel (:func:`~vdub_studio.pipeline.reel_delivery.render_reel`)
against plain ffmpeg, and its memory against the reel's length.

The reel is built from the test clips: the three parts of the integration test
(two GRID speakers and an HDTF talking head, scaled to 360x288) repeated to
``frames`` frames, in ProRes 422 HQ from 01:00:00:00, with a 24-bit stem; every
other shot is "dubbed" by a ProRes render of its frames inverted. Side by
side, best of ``repeats``:

copy
    ours: ``render_reel(..., codec="prores_hq")`` (every packet copied, the stem
    copied); ffmpeg: ``ffmpeg -i PICTURE -i STEM -map 0:v -map 1:a -c copy``, a
    remux of the picture alone, which is the least any copying delivery does.
encode
    ours: ``render_reel(..., codec="dnxhr_hqx")`` (every frame decoded and
    encoded); ffmpeg: ``ffmpeg -i PICTURE -i STEM -c:v dnxhd -profile:v dnxhr_hqx
    -pix_fmt yuv422p10le -c:a copy``.

Ratios are our throughput over ffmpeg's (> 1: faster), each side's wall time
including start-up. ``peak_rss_mb`` is the peak resident memory of a fresh
process writing the copy delivery of a reel of ``frames`` and of ``4 x frames``
frames (the picture joined four times by ``ffmpeg -f concat -c copy``;
``rss_before_mb``: the same process after its imports): it must not grow with
the length.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from vdub_studio.core.progress import Progress, null_progress

PARTS = (("grid_bbaf2n.mpg", 0, 75), ("grid_pwij3p.mpg", 0, 40), ("sadtalker_WDA_KatieHill_000.mp4", 10, 50))
SIZE = (360, 288)


def decode_parts(testdata: Path) -> list[list[np.ndarray]]:
    """The frames of :data:`PARTS`, scaled to :data:`SIZE` (decoded once per run)."""
    import cv2

    from vdub_studio.media import iter_frames

    clips = []
    for name, a, b in PARTS:
        part = []
        for _, rgb in iter_frames(testdata / "video" / name, start=a, stop=b):
            part.append(cv2.resize(rgb, SIZE, interpolation=cv2.INTER_AREA) if rgb.shape[:2] != SIZE[::-1] else rgb)
        clips.append(part)
    return clips


def build_reel(folder: Path, testdata: Path, frames: int, clips: list | None = None) -> tuple[Path, Path, list]:
    """Write the benchmark's picture, stem and dubbed shots into ``folder``; return them."""
    import av

    from vdub_studio.media import read_audio
    from vdub_studio.media.conform import CODECS
    from vdub_studio.pipeline.reel_delivery import ShotCut

    spec = CODECS["prores_hq"]
    clips = clips if clips is not None else decode_parts(testdata)

    def open_writer(path: Path, tc: str | None):
        out = av.open(str(path), "w", format="mov")
        if tc:
            out.metadata["timecode"] = tc
        s = out.add_stream(spec.encoder, rate=25)
        s.width, s.height, s.pix_fmt = *SIZE, spec.pix_fmt
        s.options = dict(spec.options)
        return out, s

    def put(out, s, rgb, i):
        f = av.VideoFrame.from_ndarray(rgb, format="rgb24").reformat(format=spec.pix_fmt)
        f.pts = i
        for p in s.encode(f):
            out.mux(p)

    picture = folder / "picture.mov"
    out, s = open_writer(picture, "01:00:00:00")
    shots, at, k = [], 0, 0
    while at < frames:
        part = clips[k % len(clips)][: frames - at]
        name = f"shot_{k + 1:03d}"
        media = None
        if k % 2 == 0:
            media = folder / f"{name}.mov"
            mo, ms = open_writer(media, None)
            for i, rgb in enumerate(part):
                put(mo, ms, 255 - rgb, i)
            for p in ms.encode():
                mo.mux(p)
            mo.close()
        for i, rgb in enumerate(part):
            put(out, s, rgb, at + i)
        shots.append(ShotCut(name, at, at + len(part), media))
        at += len(part)
        k += 1
    for p in s.encode():
        out.mux(p)
    out.close()
    take, rate = read_audio(testdata / "video" / "grid_pwij3p.mpg", rate=48000, mono=False)
    n = frames * rate // 25
    mix = np.resize(take, (n, take.shape[1]))
    ints = (np.clip(np.round(mix * 2 ** 23), -2 ** 23, 2 ** 23 - 1).astype(np.int32)) << 8
    stem = folder / "stem.wav"
    with av.open(str(stem), "w", format="wav") as c:
        st = c.add_stream("pcm_s24le", rate=rate)
        st.layout = "stereo"
        fr = av.AudioFrame.from_ndarray(np.ascontiguousarray(ints).reshape(1, -1), format="s32", layout="stereo")
        fr.sample_rate, fr.pts = rate, 0
        for p in [*st.encode(fr), *st.encode(None)]:
            c.mux(p)
    return picture, stem, shots


def _ffmpeg(args: list[str]) -> float:
    t = time.perf_counter()
    subprocess.run(["ffmpeg", "-v", "error", "-y", *args], check=True, timeout=600)
    return time.perf_counter() - t


# The child reads its peak from /proc (VmHWM): getrusage's ru_maxrss survives exec, so it would report
# the parent's memory at the fork.
_CHILD = """
import json, sys
from pathlib import Path
from vdub_studio.pipeline.reel_delivery import ShotCut, render_reel
def hwm():
    with open("/proc/self/status") as fh:
        return next(int(l.split()[1]) for l in fh if l.startswith("VmHWM:"))
job = json.loads(sys.argv[1])
shots = [ShotCut(n, a, b, m) for n, a, b, m in job["shots"]]
before = hwm()
render_reel(job["picture"], shots, job["stem"], job["out"], codec="prores_hq")
print(json.dumps({"start_kb": before, "peak_kb": hwm()}))
"""


def repeat_reel(folder: Path, picture: Path, stem: Path, shots: list, times: int) -> tuple[Path, Path, list]:
    """The reel ``times`` over: the picture joined by ``ffmpeg -f concat -c copy``, the stem and shots repeated."""
    import av
    import numpy as np

    from vdub_studio.pipeline.reel_delivery import ShotCut

    listing = folder / "repeat.txt"
    listing.write_text("".join(f"file '{picture}'\n" for _ in range(times)))
    long_picture = folder / f"picture_x{times}.mov"
    _ffmpeg(["-f", "concat", "-safe", "0", "-i", str(listing), "-c", "copy", "-timecode", "01:00:00:00",
             str(long_picture)])
    with av.open(str(stem)) as c:
        st = c.streams.audio[0]
        rate = st.rate
        ints = np.concatenate([f.to_ndarray().reshape(-1, st.channels) for f in c.decode(st)])
    long_stem = folder / f"stem_x{times}.wav"
    with av.open(str(long_stem), "w", format="wav") as c:
        st = c.add_stream("pcm_s24le", rate=rate)
        st.layout = "stereo"
        fr = av.AudioFrame.from_ndarray(np.ascontiguousarray(np.tile(ints, (times, 1))).reshape(1, -1),
                                        format="s32", layout="stereo")
        fr.sample_rate, fr.pts = rate, 0
        for p in [*st.encode(fr), *st.encode(None)]:
            c.mux(p)
    n = shots[-1].stop
    long_shots = [ShotCut(f"{s.name}_{k}", s.start + k * n, s.stop + k * n, s.media)
                  for k in range(times) for s in shots]
    return long_picture, long_stem, long_shots


def _peak_rss(picture: Path, stem: Path, shots: list, out: Path) -> tuple[float, float]:
    """Resident memory (MB) of a fresh process before and at the peak of delivering a reel (its copy delivery)."""
    job = {"picture": str(picture), "stem": str(stem), "out": str(out),
           "shots": [[s.name, s.start, s.stop, None if s.media is None else str(s.media)] for s in shots]}
    res = subprocess.run([sys.executable, "-c", _CHILD, json.dumps(job)], check=True, capture_output=True,
                         text=True, timeout=900)
    fig = json.loads(res.stdout.strip().splitlines()[-1])
    return fig["start_kb"] / 1024.0, fig["peak_kb"] / 1024.0


def run(*, testdata: Path, progress: Progress | None = None, frames: int = 310, repeats: int = 2,
        encode: bool = True) -> dict:
    """Run the benchmark (see the module's text) and return its figures (``encode=False``: the copy side only)."""
    from vdub_studio.pipeline.reel_delivery import render_reel

    progress = progress or null_progress()
    if shutil.which("ffmpeg") is None:
        return {"error": "ffmpeg is not on PATH: the baseline cannot run"}
    with tempfile.TemporaryDirectory(prefix="vdub-bench-delivery-") as d:
        d = Path(d)
        clips = decode_parts(testdata)
        picture, stem, shots = build_reel(d, testdata, frames, clips)
        progress.update(0.2, message="reel built")
        ours_copy, ours_enc, ff_copy, ff_enc = [], [], [], []
        copied = encoded = 0
        for r in range(repeats):
            t = time.perf_counter()
            res = render_reel(picture, shots, stem, d / "ours.mov", codec="prores_hq", overwrite=True)
            ours_copy.append(time.perf_counter() - t)
            copied = res.copied_frames
            ff_copy.append(_ffmpeg(["-i", str(picture), "-i", str(stem), "-map", "0:v", "-map", "1:a", "-c", "copy",
                                    str(d / "ff.mov")]))
            if encode:
                t = time.perf_counter()
                res = render_reel(picture, shots, stem, d / "ours_dnx.mov", codec="dnxhr_hqx", overwrite=True)
                ours_enc.append(time.perf_counter() - t)
                encoded = res.encoded_frames
                ff_enc.append(_ffmpeg(["-i", str(picture), "-i", str(stem), "-map", "0:v", "-map", "1:a", "-c:v",
                                       "dnxhd", "-profile:v", "dnxhr_hqx", "-pix_fmt", "yuv422p10le", "-c:a", "copy",
                                       str(d / "ff_dnx.mov")]))
            progress.update(0.2 + 0.5 * (r + 1) / repeats, message="timing")
        start, short = _peak_rss(picture, stem, shots, d / "rss_1.mov")
        long_ = _peak_rss(*repeat_reel(d, picture, stem, shots, 4), d / "rss_4.mov")[1]
    progress.update(1.0)
    fig = {
        "frames": frames, "shots": len(shots), "dubbed_shots": sum(s.dubbed for s in shots),
        "copied_frames": copied,
        "copy_s": round(min(ours_copy), 3), "ffmpeg_remux_s": round(min(ff_copy), 3),
        "copy_ratio": round(min(ff_copy) / min(ours_copy), 3),
        "rss_before_mb": round(start, 1),
        "peak_rss_mb": {str(frames): round(short, 1), str(4 * frames): round(long_, 1)},
        "peak_rss_growth_mb": round(long_ - short, 1),
    }
    if encode:
        fig.update(encoded_frames_dnxhr=encoded, encode_s=round(min(ours_enc), 3),
                   ffmpeg_dnxhr_s=round(min(ff_enc), 3), encode_ratio=round(min(ff_enc) / min(ours_enc), 3))
    return fig
