"""Media I/O on the real clips of ../shared/testdata."""

from __future__ import annotations

import json
import subprocess
from fractions import Fraction

import numpy as np
import pytest

from tests.conftest import require
from vdub_studio.media import VideoReader, iter_frames, probe, read_audio, transcode_passthrough

pytestmark = pytest.mark.integration

CLIPS = {
    "grid_bbaf2n.mpg": (75, (360, 288)),
    "grid_pwij3p.mpg": (75, (360, 288)),
    "grid_id2_vcd_swwp2s.mpg": (75, (360, 288)),
    "sadtalker_WDA_KatieHill_000.mp4": (200, (512, 512)),
    "sadtalker_WDA_AlexandriaOcasioCortez_000.mp4": (200, (512, 512)),
}


@pytest.mark.parametrize("name", sorted(CLIPS))
def test_every_frame_decodes(testdata, name):
    path = require(testdata / "video" / name)
    count, (w, h) = CLIPS[name]
    info = probe(path)
    assert info.n_frames == count and info.fps == Fraction(25) and not info.is_vfr
    assert (info.width, info.height) == (w, h)
    n = 0
    for t, rgb in iter_frames(path):
        assert t == n
        assert rgb.shape == (h, w, 3) and rgb.dtype == np.uint8 and rgb.flags.c_contiguous
        n += 1
    assert n == count
    assert info.audio and read_audio(path)[0].size > 0


def test_random_access_on_mpeg1(testdata):
    path = require(testdata / "video" / "grid_pwij3p.mpg")
    ref = {t: rgb for t, rgb in iter_frames(path) if t in (0, 13, 36, 37, 61, 74)}
    with VideoReader(path, cache_size=2) as reader:
        for t in (61, 13, 74, 36, 0, 37):
            np.testing.assert_array_equal(reader.frame(t), ref[t])


def test_passthrough_carries_the_dubber_audio(testdata, tmp_path):
    target = require(testdata / "video" / "grid_bbaf2n.mpg")
    dubber = require(testdata / "video" / "grid_pwij3p.mpg")
    out = transcode_passthrough(target, tmp_path / "dub.mp4", audio=dubber)
    info = json.loads(subprocess.run(
        ["ffprobe", "-v", "error", "-show_streams", "-of", "json", str(out)],
        check=True, capture_output=True, text=True).stdout)
    v = next(s for s in info["streams"] if s["codec_type"] == "video")
    a = next(s for s in info["streams"] if s["codec_type"] == "audio")
    assert int(v["nb_frames"]) == 75 and Fraction(v["r_frame_rate"]) == 25
    assert float(v["duration"]) == pytest.approx(3.0, abs=0.04)
    assert float(a["start_time"]) == pytest.approx(0.0, abs=1e-6)
    assert probe(out).n_frames == probe(target).n_frames

    ours, rate = read_audio(out)
    dub, _ = read_audio(dubber)
    own, _ = read_audio(target)
    n = min(len(ours), len(dub), len(own))
    assert len(ours) == pytest.approx(3.0 * rate, abs=rate * 0.04)
    corr_dub = np.corrcoef(ours[:n], dub[:n])[0, 1]
    corr_own = np.corrcoef(ours[:n], own[:n])[0, 1]
    assert corr_dub > 0.95, corr_dub  # sample-aligned: no leftover encoder offset
    assert abs(corr_own) < 0.3, corr_own


def test_io_benchmark_reports_ratios(testdata, need_ffmpeg_cli):
    from vdub_studio.bench import BENCHMARKS
    from vdub_studio.bench.io import run

    assert BENCHMARKS["io"] == "vdub_studio.bench.io"
    require(testdata / "video" / "grid_bbaf2n.mpg")
    out = run(testdata=testdata, clips=("grid_bbaf2n.mpg",), repeats=1, encode_repeats=1)
    json.dumps(out)  # JSON-ready
    for key in ("decode_ratio", "encode_ratio", "decode_ratio_cpu", "encode_ratio_cpu"):
        assert 0 < out[key] < 100, key
    clip = out["clips"]["grid_bbaf2n.mpg"]
    assert clip["frames"] == 75 and clip["decode_fps"] > 0 and clip["ffmpeg_encode_fps"] > 0
    assert out["ffmpeg_version"] and out["threads"] == 2


@pytest.fixture
def need_ffmpeg_cli():
    import shutil

    if shutil.which("ffmpeg") is None:
        pytest.skip("ffmpeg CLI not installed")
