"""read_audio(): resampling, channels, track choice, plain audio files, missing tracks."""

from __future__ import annotations

import numpy as np
import pytest

from tests.media.conftest import write_wav
from vdub_studio.core.errors import MediaError
from vdub_studio.media import AudioSource, as_audio_source, probe, read_audio, resample_samples


def _peak_hz(x: np.ndarray, rate: int) -> float:
    spec = np.abs(np.fft.rfft(x * np.hanning(len(x))))
    return float(np.fft.rfftfreq(len(x), 1 / rate)[np.argmax(spec)])


def test_default_is_16k_mono(clips):
    samples, rate = read_audio(clips["odd"])
    assert rate == 16000 and samples.dtype == np.float32 and samples.ndim == 1
    assert len(samples) == pytest.approx(0.48 * 16000, abs=0.03 * 16000)
    assert _peak_hz(samples[1000:7000], rate) == pytest.approx(440, abs=5)
    assert np.abs(samples).max() <= 1.0
    assert np.sqrt(np.mean(samples[1000:7000] ** 2)) == pytest.approx(0.5 / np.sqrt(2), rel=0.1)


def test_original_rate_and_channels(clips):
    samples, rate = read_audio(clips["odd"], rate=None, mono=False)
    assert rate == 44100 and samples.shape[1] == 2 and samples.flags.c_contiguous
    np.testing.assert_allclose(samples[:, 0], samples[:, 1], atol=0.03)  # AAC codes L and R jointly
    assert _peak_hz(samples[3000:18000, 0], rate) == pytest.approx(440, abs=5)


def test_second_track(clips):
    first, _ = read_audio(clips["tone"], stream=0)
    second, rate = read_audio(clips["tone"], stream=1)
    assert _peak_hz(first[2000:12000], rate) == pytest.approx(440, abs=5)
    assert _peak_hz(second[2000:12000], rate) == pytest.approx(660, abs=5)
    with pytest.raises(MediaError, match="no audio track 2"):
        read_audio(clips["tone"], stream=2)


def test_no_audio_track(clips):
    with pytest.raises(MediaError, match="has no audio track"):
        read_audio(clips["silent"])


def test_plain_wav_and_flac(tmp_path, need_ffmpeg):
    import subprocess

    t = np.arange(48000) / 48000
    tone = 0.3 * np.sin(2 * np.pi * 1000 * t)
    wav = write_wav(tmp_path / "a.wav", np.stack([tone, -tone], axis=1), 48000)
    samples, rate = read_audio(wav, rate=None, mono=False)
    assert rate == 48000 and samples.shape == (48000, 2)
    np.testing.assert_allclose(samples[:, 0], tone, atol=1e-4)
    mono, _ = read_audio(wav, rate=None)
    assert np.abs(mono).max() < 1e-3  # plain average of opposite channels
    flac = tmp_path / "a.flac"
    subprocess.run(["ffmpeg", "-v", "error", "-i", str(wav), str(flac)], check=True)
    s16, rate = read_audio(flac, rate=16000, mono=False)
    assert rate == 16000 and len(s16) == pytest.approx(16000, abs=64)
    assert _peak_hz(s16[:, 0], rate) == pytest.approx(1000, abs=5)


@pytest.mark.parametrize("name", ["text", "noise"])
def test_non_media(clips, name):
    with pytest.raises(MediaError):
        read_audio(clips[name])


def test_missing():
    with pytest.raises(MediaError, match="not found"):
        read_audio("/nonexistent/a.wav")


def test_bad_rate(clips):
    with pytest.raises(ValueError):
        read_audio(clips["odd"], rate=0)


def test_resample_samples():
    x = np.sin(2 * np.pi * 100 * np.arange(8000) / 8000).astype(np.float32)
    y = resample_samples(x[:, None], 8000, 16000, 2)
    assert y.shape == (16000, 2) and y.dtype == np.float32
    assert _peak_hz(y[:, 1], 16000) == pytest.approx(100, abs=2)


def test_audio_source_forms(clips, tmp_path):
    assert as_audio_source(clips["tone"]).path == clips["tone"]
    assert as_audio_source((clips["tone"], 1)).stream == 1
    src = as_audio_source((np.zeros((10, 2)), 8000))
    assert (src.rate, src.channels, src.sample_rate) == (8000, 2, 8000)
    with pytest.raises(TypeError):
        as_audio_source(3)
    with pytest.raises(ValueError):
        AudioSource.from_samples(np.zeros(0), 8000)
    with pytest.raises(MediaError, match="has no audio track"):
        AudioSource.from_file(clips["silent"]).check()
    data = np.ones(4, np.float32)
    src = AudioSource.from_samples(data, 100)
    data[:] = 0
    assert src.samples.sum() == 4  # copied


@pytest.mark.parametrize("ext", ["mkv", "mp4"])
def test_audio_aligned_to_first_video_frame(tmp_path, ext):
    from tests.media.conftest import write_clip

    clip = write_clip(tmp_path / f"late.{ext}", n=25, audio=(16000, 1, 0.5), audio_offset=0.2)
    info = probe(clip)
    assert info.audio[0].start_time > info.start_time + 0.1
    samples, rate = read_audio(clip)
    onset = int(np.flatnonzero(np.abs(samples) > 0.05)[0])
    assert onset == pytest.approx(0.2 * rate, abs=rate // 500)  # within 2 ms
    raw, _ = read_audio(clip, align=False)
    assert int(np.flatnonzero(np.abs(raw) > 0.05)[0]) < onset - rate // 20
