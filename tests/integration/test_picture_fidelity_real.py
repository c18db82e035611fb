"""Picture fidelity of exports: source bit depth, colour tags and timecode kept; delivery formats.

The material is made from the shared clips in ``tmp_path`` with ffmpeg: a 10-bit
4:2:2 ProRes 422 HQ 1080p clip with timecode 01:00:00:00 at 23.976 fps (no
colour tags, as ffmpeg writes it), and a small 29.97 fps drop-frame one tagged
BT.709.
"""

from __future__ import annotations

import json
import subprocess
from fractions import Fraction
from pathlib import Path

import av
import numpy as np
import pytest

from tests.conftest import require
from vdub_studio.core.project import Project
from vdub_studio.media import probe
from vdub_studio.media.timecode import source_timecode
from vdub_studio.pipeline.dub import analyse, build_renderer, render_project

pytestmark = pytest.mark.integration

KATIE = "sadtalker_WDA_KatieHill_000.mp4"
OCASIO = "sadtalker_WDA_AlexandriaOcasioCortez_000.mp4"


def _ffmpeg(*args: str) -> None:
    proc = subprocess.run(["ffmpeg", "-nostdin", "-hide_banner", "-loglevel", "error", "-y", *args],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr


def _streams(path: Path) -> list[dict]:
    out = subprocess.run(["ffprobe", "-v", "error", "-show_streams", "-of", "json", str(path)], capture_output=True,
                         text=True, check=True).stdout
    return json.loads(out)["streams"]


def _planes(path: Path) -> list[list[np.ndarray]]:
    """Every frame's planes as decoded (no conversion), as uint16 arrays."""
    frames = []
    with av.open(str(path)) as c:
        for f in c.decode(video=0):
            frames.append([np.frombuffer(p, np.uint16).reshape(p.height, -1)[:, :p.width].copy() for p in f.planes])
    return frames


def _psnr(a: np.ndarray, b: np.ndarray, peak: float = 1023.0) -> float:
    mse = float(np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2))
    return float("inf") if mse == 0 else 10 * np.log10(peak * peak / mse)


@pytest.mark.slow
def test_ten_bit_prores_in_gives_ten_bit_prores_out_untouched_as_a_plain_transcode(testdata, tmp_path):
    clip = require(testdata / "video" / KATIE)
    dubber = require(testdata / "video" / OCASIO)
    src = tmp_path / "hq.mov"
    _ffmpeg("-i", str(clip), "-t", "2", "-vf", "scale=700:700,pad=1920:1080:610:190,fps=24000/1001",
            "-c:v", "prores_ks", "-profile:v", "3", "-vendor", "apl0", "-pix_fmt", "yuv422p10le",
            "-timecode", "01:00:00:00", "-c:a", "pcm_s16le", str(src))
    plain = tmp_path / "plain.mov"
    _ffmpeg("-i", str(src), "-c:v", "prores_ks", "-profile:v", "3", "-vendor", "apl0", "-pix_fmt", "yuv422p10le",
            "-c:a", "copy", str(plain))
    short_dubber = tmp_path / "dubber.mp4"
    _ffmpeg("-i", str(dubber), "-t", "2", "-c:v", "libx264", "-crf", "12", "-c:a", "aac", str(short_dubber))
    proj = Project.create(tmp_path / "hq.vdub", src, short_dubber)
    res = analyse(proj)
    renderer = build_renderer(proj, target=res["target_track"], motion=res["motion"])
    out = tmp_path / "dub.mov"
    try:
        n = render_project(proj, out, fmt="prores", renderer=renderer, provenance=False)
        boxes = [renderer.render_patch(t, lambda b: np.zeros((b[3] - b[1], b[2] - b[0], 3), np.uint8),
                                       (1080, 1920)) for t in range(n)]
    finally:
        renderer.close()
    info, src_info = probe(out), probe(src)
    assert info.pix_fmt == "yuv422p10le" and info.fps == Fraction(24000, 1001) and n == src_info.timeline_frames
    video = next(s for s in _streams(out) if s["codec_type"] == "video")
    assert video["profile"] == "HQ"
    # colour tags copied (the source states only its range), none invented
    assert info.colour == src_info.colour and info.colour.matrix == 2 and info.colour.primaries == 2
    assert source_timecode(out) == "01:00:00:00"
    ours, theirs, orig = _planes(out), _planes(plain), _planes(src)
    changed_frames = 0
    for t, got in enumerate(boxes):
        top = 0 if got is None else got[0].roi[1]  # rows above the mouth's box: untouched
        if got is not None:
            changed_frames += 1
        if top == 0:
            top = 1080
        for k in range(3):
            # the untouched area is what a plain ProRes transcode gives, sample for sample
            np.testing.assert_array_equal(ours[t][k][:top], theirs[t][k][:top])
        assert abs(_psnr(ours[t][0][:top], orig[t][0][:top]) - _psnr(theirs[t][0][:top], orig[t][0][:top])) <= 0.2
    assert changed_frames > 10
    # and the mouth did change
    assert any(not np.array_equal(ours[t][0], theirs[t][0]) for t in range(n))


def test_delivery_formats_keep_tags_depth_and_drop_frame_timecode(testdata, tmp_path):
    clip = require(testdata / "video" / KATIE)
    dubber = require(testdata / "video" / OCASIO)
    src = tmp_path / "df.mov"
    _ffmpeg("-i", str(clip), "-t", "1.2", "-vf",
            "scale=320:320,fps=30000/1001,setparams=color_primaries=bt709:color_trc=bt709:colorspace=bt709:range=tv",
            "-c:v", "prores_ks",
            "-profile:v", "3", "-pix_fmt", "yuv422p10le", "-color_primaries", "bt709", "-color_trc", "bt709",
            "-colorspace", "bt709", "-color_range", "tv", "-timecode", "00:00:59;28", "-c:a", "pcm_s16le",
            str(src))
    src_info = probe(src)
    assert source_timecode(src) == "00:00:59;28" and src_info.colour.matrix == 1
    proj = Project.create(tmp_path / "df.vdub", src, dubber)
    rng = (3, 13)  # starts 3 frames in: 59;28 + 3 crosses the minute, where ;00 and ;01 are skipped
    for fmt, codec, profile in (("prores4444", "prores", "4444"), ("dnxhr", "dnxhd", "DNXHR HQX")):
        out = tmp_path / f"{fmt}.mov"
        assert render_project(proj, out, fmt=fmt, passthrough=True, frame_range=rng, provenance=False) == 10
        video = next(s for s in _streams(out) if s["codec_type"] == "video")
        assert (video["codec_name"], video["profile"]) == (codec, profile)
        assert int(video["bits_per_raw_sample"]) >= 10
        assert (video["color_primaries"], video["color_transfer"], video["color_space"], video["color_range"]) == (
            "bt709", "bt709", "bt709", "tv")
        assert source_timecode(out) == "00:01:00;03"
        assert probe(out).fps == Fraction(30000, 1001)
    seq = tmp_path / "frames16"
    assert render_project(proj, seq, fmt="png16", passthrough=True, frame_range=rng, provenance=False) == 10
    import cv2

    first = cv2.imread(str(seq / "frame_000000.png"), cv2.IMREAD_UNCHANGED)
    assert first.dtype == np.uint16 and first.shape == (320, 320, 3)
    # the 10-bit samples survive: the 16-bit values are not an 8-bit picture scaled up
    assert np.mean(first % 257 != 0) > 0.5
    with av.open(str(src)) as c:
        for i, f in enumerate(c.decode(video=0)):
            if i == rng[0]:
                want = f.to_ndarray(format="rgb48le", src_colorspace=1)
                break
    np.testing.assert_array_equal(cv2.cvtColor(first, cv2.COLOR_BGR2RGB), want)
    # the OpenEXR sequence: the same frame in linear light, half floats; names, rate, primaries, timecode
    from vdub_studio.media.exr import linearise, read_exr

    plates = tmp_path / "plates"
    assert render_project(proj, plates, fmt="exr", passthrough=True, frame_range=rng, provenance=False) == 10
    assert sorted(p.name for p in plates.iterdir()) == ["audio.wav"] + [f"frame_{k:06d}.exr" for k in range(10)]
    rgb, header = read_exr(plates / "frame_000000.exr")
    lin = linearise(want.astype(np.float32) / 65535.0, "bt709")
    assert np.all(np.abs(rgb - lin) <= np.abs(lin) * 2.0 ** -11 + 2.0 ** -24)
    assert header["framesPerSecond"] == Fraction(30000, 1001)
    assert np.allclose(header["chromaticities"][:2], (0.64, 0.33))
    tc = header["timeCode"]
    assert (tc.hours, tc.minutes, tc.seconds, tc.frame, tc.dropFrame) == (0, 1, 0, 3, True)
