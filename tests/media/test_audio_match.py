"""Placing a take in a stem by cross-correlation; source timecodes of clips and BWF stems."""

from __future__ import annotations

import av
import numpy as np
import pytest

from vdub_studio.media import read_audio
from vdub_studio.media.audio_match import COARSE_ABOVE, match_audio
from vdub_studio.media.timecode import start_of_day, timecode_seconds

RATE = 16000


def _speechlike(rng, seconds: float, rate: int = RATE) -> np.ndarray:
    """Bursts of coloured noise with pauses: energy that comes and goes, like speech."""
    n = int(seconds * rate)
    gate = np.repeat(rng.random(int(seconds * 8) + 1) > 0.4, rate // 8)[:n]
    noise = np.convolve(rng.standard_normal(n), np.hanning(9), mode="same")
    return (0.3 * gate * noise).astype(np.float32)


@pytest.mark.parametrize("lag", [0, 1, 12345, -777])
def test_take_is_found_to_the_sample(lag):
    rng = np.random.default_rng(lag & 0xFF)
    take = _speechlike(rng, 2.0)
    stem = 0.2 * _speechlike(rng, 4.0)          # another voice under it
    a, b = max(lag, 0), max(-lag, 0)
    m = min(len(take) - b, len(stem) - a)
    stem[a:a + m] += take[b:b + m]
    res = match_audio(take, stem, RATE)
    assert res.lag == lag
    assert res.confidence > 0.9 and res.runner_up < 0.3
    assert res.overlap == m


def test_unrelated_audio_has_no_confidence():
    rng = np.random.default_rng(5)
    res = match_audio(_speechlike(rng, 1.5), _speechlike(rng, 4.0), RATE)
    assert res.confidence < 0.15


def test_long_stem_is_searched_coarse_then_fine():
    rng = np.random.default_rng(9)
    rate = 48000
    take = _speechlike(rng, 2.0, rate)
    stem = 0.1 * _speechlike(rng, COARSE_ABOVE / rate + 1.0, rate)
    lag = 3_000_017
    stem[lag:lag + len(take)] += take
    res = match_audio(take, stem, rate)
    assert res.lag == lag and res.confidence > 0.9


def test_empty_signals_are_refused():
    with pytest.raises(ValueError):
        match_audio(np.zeros(0), np.ones(10), RATE)


def test_timecode_of_a_mov_and_of_a_bwf_stem(tmp_path):
    mov = tmp_path / "tc.mov"
    with av.open(str(mov), "w", format="mov") as c:
        vs = c.add_stream("mjpeg", rate=25)
        vs.width, vs.height, vs.pix_fmt = 32, 32, "yuvj420p"
        vs.metadata["timecode"] = "01:00:10:05"
        for i in range(3):
            f = av.VideoFrame.from_ndarray(np.zeros((32, 32, 3), np.uint8), format="rgb24").reformat(format="yuvj420p")
            f.pts = i
            for p in vs.encode(f):
                c.mux(p)
        for p in vs.encode(None):
            c.mux(p)
    assert start_of_day(mov) == pytest.approx(3610.2)
    wav = tmp_path / "stem.wav"
    with av.open(str(wav), "w", format="wav", options={"write_bext": "1"}) as c:
        c.metadata["time_reference"] = str(3610 * 48000)
        a = c.add_stream("pcm_s16le", rate=48000)
        a.layout = "mono"
        fr = av.AudioFrame.from_ndarray(np.zeros((1, 480), np.int16), format="s16", layout="mono")
        fr.sample_rate, fr.pts = 48000, 0
        for p in a.encode(fr):
            c.mux(p)
        for p in a.encode(None):
            c.mux(p)
    assert start_of_day(wav) == pytest.approx(3610.0)
    assert read_audio(wav, rate=None)[0].size == 480


def test_drop_frame_timecode():
    # 01:00:00;02 at 29.97: frame 107892 + 2 of real time at 30000/1001
    assert timecode_seconds("01:00:00;02", 30000 / 1001) == pytest.approx(107894 * 1001 / 30000)
