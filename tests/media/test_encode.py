"""Encoding: frame-exact pass-through, audio at 0, trimming and padding, formats, atomicity."""

from __future__ import annotations

import os
from fractions import Fraction
from pathlib import Path

import av
import numpy as np
import pytest

from tests.media.conftest import ffprobe, gradient, write_clip
from vdub_studio.core.errors import Cancelled, MediaError
from vdub_studio.core.progress import Progress
from vdub_studio.media import (
    AudioSource,
    VideoWriter,
    iter_frames,
    probe,
    read_audio,
    transcode_passthrough,
)
from vdub_studio.media.encode import PNG_AUDIO, PNG_PATTERN


def _leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if ".part" in p.name or ".old-" in p.name)


def _video_stream(info: dict) -> dict:
    return next(s for s in info["streams"] if s["codec_type"] == "video")


def _audio_streams(info: dict) -> list[dict]:
    return [s for s in info["streams"] if s["codec_type"] == "audio"]


def test_passthrough_mp4_keeps_count_rate_duration(clips, tmp_path, need_ffmpeg):
    out = transcode_passthrough(clips["long"], tmp_path / "out.mp4")
    info = ffprobe(out)
    v = _video_stream(info)
    assert v["codec_name"] == "h264" and v["pix_fmt"] == "yuv420p"
    assert int(v["nb_frames"]) == 80
    assert Fraction(v["r_frame_rate"]) == Fraction(25) and Fraction(v["avg_frame_rate"]) == Fraction(25)
    assert float(v["start_time"]) == pytest.approx(0.0, abs=1e-6)
    assert float(v["duration"]) == pytest.approx(3.2, abs=1 / 25)
    (a,) = _audio_streams(info)
    assert a["codec_name"] == "aac" and int(a["sample_rate"]) == 48000 and int(a["channels"]) == 2
    assert float(a["start_time"]) == pytest.approx(0.0, abs=1e-6)
    assert float(a["duration"]) == pytest.approx(3.2, abs=1 / 25)
    # the content is the source's, frame for frame
    for (t, ours), (_, src) in zip(iter_frames(out), iter_frames(clips["long"]), strict=True):
        assert abs(float(ours.mean()) - float(src.mean())) < 1.5, t
    assert _leftovers(tmp_path) == []
    assert (os.stat(out).st_mode & 0o777) != 0o600  # not left with mkstemp's private mode


def test_aac_priming_is_compensated(tmp_path, need_ffmpeg):
    rate = 48000
    click = np.zeros(rate * 2, np.float32)
    click[rate : rate + 48] = 0.9  # a 1 ms click at exactly 1.000 s
    out = tmp_path / "click.mp4"
    with VideoWriter(out, fps=25, width=64, height=48, audio=(click, rate)) as w:
        for t in range(50):
            w.write(np.zeros((48, 64, 3), np.uint8))
    info = ffprobe(out)
    (a,) = _audio_streams(info)
    assert float(a["start_time"]) == pytest.approx(0.0, abs=1e-6)
    # the encoder's 1024 priming samples are stamped before 0 and cut by the edit list
    assert float(info["first_audio_packet"][0]["pts_time"]) == pytest.approx(-1024 / rate, abs=1e-4)
    decoded, r = read_audio(out, rate=None)
    assert r == rate
    assert int(np.argmax(np.abs(decoded))) == pytest.approx(rate, abs=rate // 1000)  # within 1 ms


def test_longer_audio_is_trimmed_shorter_is_padded(clips, tmp_path, need_ffmpeg):
    # "tone" has 1 s of audio for 1 s of video; use it against a 3.2 s and a 0.4 s video
    long_out = transcode_passthrough(clips["long"], tmp_path / "padded.mp4", audio=clips["tone"])
    (a,) = _audio_streams(ffprobe(long_out))
    assert float(a["duration"]) == pytest.approx(3.2, abs=1 / 25)
    samples, rate = read_audio(long_out, rate=None)
    assert np.abs(samples[int(0.1 * rate) : int(0.9 * rate)]).max() > 0.3
    assert np.abs(samples[int(1.2 * rate) : int(3.1 * rate)]).max() < 1e-3  # silence after the source ends

    short = write_clip(tmp_path / "short.mp4", n=10)  # 0.4 s of video
    short_out = transcode_passthrough(short, tmp_path / "trimmed.mp4", audio=clips["long"])
    info = ffprobe(short_out)
    (a,) = _audio_streams(info)
    assert float(a["duration"]) == pytest.approx(0.4, abs=1 / 25)
    assert int(_video_stream(info)["nb_frames"]) == 10


def test_silent_source_with_audio_from_elsewhere(clips, tmp_path, need_ffmpeg):
    out = transcode_passthrough(clips["silent"], tmp_path / "dub.mp4", audio=(clips["tone"], 1))
    (a,) = _audio_streams(ffprobe(out))
    assert int(a["sample_rate"]) == 16000 and int(a["channels"]) == 1
    samples, rate = read_audio(out)
    spec = np.abs(np.fft.rfft(samples[800:6400]))
    assert np.fft.rfftfreq(5600, 1 / rate)[np.argmax(spec)] == pytest.approx(660, abs=6)  # the second track
    # no audio at all when the source has none and none is given
    bare = transcode_passthrough(clips["silent"], tmp_path / "bare.mp4")
    assert _audio_streams(ffprobe(bare)) == []
    muted = transcode_passthrough(clips["tone"], tmp_path / "muted.mp4", audio=False)
    assert _audio_streams(ffprobe(muted)) == []


def test_audio_from_a_file_without_audio_fails_before_writing(clips, tmp_path):
    out = tmp_path / "x.mp4"
    with pytest.raises(MediaError, match="has no audio track"):
        transcode_passthrough(clips["odd"], out, audio=clips["silent"])
    assert list(tmp_path.iterdir()) == []


def test_odd_size_mp4_is_padded_to_even(tmp_path, need_ffmpeg):
    img = gradient(61, 35)
    out = tmp_path / "odd.mp4"
    with VideoWriter(out, fps=Fraction(30000, 1001), width=61, height=35, crf=0) as w:
        for _ in range(3):
            w.write(img)
    v = _video_stream(ffprobe(out))
    assert (v["width"], v["height"]) == (62, 36)
    assert Fraction(v["r_frame_rate"]) == Fraction(30000, 1001)
    (_, rgb), *_ = iter_frames(out)
    assert np.abs(rgb[:35, :61].astype(int) - img.astype(int)).mean() < 2
    assert np.abs(rgb[:35, 61].astype(int) - img[:, 60].astype(int)).mean() < 3  # edge repeated


def test_prores_mov(clips, tmp_path, need_ffmpeg):
    out = transcode_passthrough(clips["odd"], tmp_path / "out.mov")
    info = ffprobe(out)
    v = _video_stream(info)
    assert v["codec_name"] == "prores" and v["pix_fmt"] == "yuv422p10le"
    assert int(v["nb_frames"]) == 12 and Fraction(v["r_frame_rate"]) == 25
    assert (v["width"], v["height"]) == (360, 288)
    (a,) = _audio_streams(info)
    assert a["codec_name"] == "pcm_s16le" and int(a["sample_rate"]) == 44100
    assert float(a["start_time"]) == pytest.approx(0.0, abs=1e-6)
    assert float(a["duration"]) == pytest.approx(12 / 25, abs=1e-3)
    for (t, ours), (_, src) in zip(iter_frames(out), iter_frames(clips["odd"]), strict=True):
        assert np.abs(ours.astype(int) - src.astype(int)).mean() < 1.5


def test_png_sequence_is_lossless_with_wav(tmp_path):
    rng = np.random.default_rng(1)
    frames = [rng.integers(0, 256, (35, 61, 3), dtype=np.uint8) for _ in range(4)]
    tone = 0.25 * np.sin(2 * np.pi * 300 * np.arange(8000) / 8000)
    out = tmp_path / "seq"
    with VideoWriter(out, fps=10, width=61, height=35, format="png", audio=(tone, 8000)) as w:
        for f in frames:
            w.write(f)
    names = sorted(p.name for p in out.iterdir())
    assert names == sorted([PNG_PATTERN.format(i) for i in range(4)] + [PNG_AUDIO])
    for i, f in enumerate(frames):
        with av.open(str(out / PNG_PATTERN.format(i))) as c:
            np.testing.assert_array_equal(next(c.decode(video=0)).to_ndarray(format="rgb24"), f)
    samples, rate = read_audio(out / PNG_AUDIO, rate=None)
    assert rate == 8000 and len(samples) == 3200  # trimmed to 4 frames at 10 fps
    np.testing.assert_allclose(samples, tone[:3200], atol=1e-4)
    assert _leftovers(tmp_path) == []
    # rewriting replaces the folder as a whole
    with VideoWriter(out, fps=10, width=61, height=35, format="png") as w:
        w.write(frames[0])
    assert sorted(p.name for p in out.iterdir()) == [PNG_PATTERN.format(0)]
    assert _leftovers(tmp_path) == []


def test_unwritable_output(clips, tmp_path):
    blocker = tmp_path / "file.txt"
    blocker.write_text("x")
    for target in [blocker / "out.mp4", blocker / "sub" / "out.mov", blocker / "seq"]:
        with pytest.raises(MediaError, match="not a folder"):
            VideoWriter(target, fps=25, width=64, height=48)
    with pytest.raises(MediaError, match="not a folder"):
        transcode_passthrough(clips["odd"], blocker / "out.mp4")
    folder = tmp_path / "taken.mp4"
    folder.mkdir()
    with pytest.raises(MediaError, match="is a folder"):
        VideoWriter(folder, fps=25, width=64, height=48)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file.txt", "taken.mp4"]


@pytest.mark.skipif(os.geteuid() == 0, reason="root can write into read-only folders")
def test_read_only_folder(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        with pytest.raises(MediaError, match="not writable"):
            VideoWriter(ro / "out.mp4", fps=25, width=64, height=48)
    finally:
        ro.chmod(0o755)


def test_error_inside_writer_leaves_nothing(tmp_path):
    for name, fmt in [("a.mp4", "mp4"), ("a.mov", "prores"), ("seq", "png")]:
        with pytest.raises(RuntimeError):
            with VideoWriter(tmp_path / name, fps=25, width=64, height=48, format=fmt,
                             audio=(np.zeros(800), 8000)) as w:
                w.write(np.zeros((48, 64, 3), np.uint8))
                raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []


def test_cancel_leaves_nothing(clips, tmp_path):
    progress = Progress(lambda f, m: progress.cancel() if f > 0.3 else None)
    with pytest.raises(Cancelled):
        transcode_passthrough(clips["long"], tmp_path / "out.mp4", progress=progress)
    assert list(tmp_path.iterdir()) == []


def test_existing_output_replaced_only_on_success(clips, tmp_path):
    out = tmp_path / "out.mp4"
    out.write_bytes(b"old")
    with pytest.raises(RuntimeError):
        with VideoWriter(out, fps=25, width=64, height=48) as w:
            w.write(np.zeros((48, 64, 3), np.uint8))
            raise RuntimeError("boom")
    assert out.read_bytes() == b"old"
    transcode_passthrough(clips["silent"], out)
    assert probe(out).n_frames == 10


def test_writer_validates(tmp_path):
    with pytest.raises(ValueError):
        VideoWriter(tmp_path / "a.mp4", fps=0, width=64, height=48)
    with pytest.raises(ValueError):
        VideoWriter(tmp_path / "a.mp4", fps=25, width=64, height=48, format="avi")
    with pytest.raises(ValueError):
        VideoWriter(tmp_path / "a.mp4", fps=25, width=64, height=48, preset="turbo")
    with VideoWriter(tmp_path / "a.mp4", fps=25, width=64, height=48) as w:
        with pytest.raises(ValueError, match="shape"):
            w.write(np.zeros((48, 63, 3), np.uint8))
        w.write(np.zeros((48, 64, 3), np.uint8))
    with pytest.raises(MediaError, match="No frame"):
        with VideoWriter(tmp_path / "b.mp4", fps=25, width=64, height=48):
            pass
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.mp4"]


def test_audio_source_samples_stereo(tmp_path, need_ffmpeg):
    t = np.arange(16000) / 16000
    stereo = np.stack([0.4 * np.sin(2 * np.pi * 500 * t), np.zeros_like(t)], axis=1)
    out = tmp_path / "st.mov"
    with VideoWriter(out, fps=25, width=64, height=48, audio=AudioSource.from_samples(stereo, 16000)) as w:
        for _ in range(25):
            w.write(np.zeros((48, 64, 3), np.uint8))
    samples, rate = read_audio(out, rate=None, mono=False)
    assert samples.shape == (16000, 2)
    np.testing.assert_allclose(samples, stereo, atol=1e-4)


def test_passthrough_keeps_a_late_audio_start(tmp_path):
    clip = write_clip(tmp_path / "late.mkv", n=25, audio=(16000, 1, 0.5), audio_offset=0.2)
    out = transcode_passthrough(clip, tmp_path / "out.mp4")
    samples, rate = read_audio(out)
    assert int(np.flatnonzero(np.abs(samples) > 0.05)[0]) == pytest.approx(0.2 * rate, abs=rate // 500)


@pytest.mark.parametrize("name", ["col.mp4", "col.mov"])
def test_saturated_colours_round_trip(tmp_path, name, need_ffmpeg):
    colours = [(255, 0, 0), (0, 255, 0), (0, 0, 255), (255, 255, 0), (128, 128, 128), (20, 200, 90)]
    img = np.zeros((64, 96, 3), np.uint8)
    for i, c in enumerate(colours):
        img[:, 16 * i : 16 * i + 16] = c
    out = tmp_path / name
    with VideoWriter(out, fps=25, width=96, height=64, crf=0) as w:
        for _ in range(2):
            w.write(img)
    v = _video_stream(ffprobe(out))
    assert v.get("color_space") == "bt709" and v.get("color_range") == "tv"
    (_, rgb), *_ = iter_frames(out)
    centres = rgb[32, 8::16].astype(int)
    np.testing.assert_allclose(centres, np.array(colours), atol=3)


def test_surround_audio_is_downmixed_keeping_the_centre(tmp_path, need_ffmpeg):
    import subprocess

    wav = tmp_path / "51.wav"
    subprocess.run(["ffmpeg", "-v", "error", "-f", "lavfi", "-i", "sine=f=500:d=1:sample_rate=48000",
                    "-af", "pan=5.1|FC=c0", str(wav)], check=True)
    six, _ = read_audio(wav, rate=None, mono=False)
    assert six.shape[1] == 6
    out = tmp_path / "st.mp4"     # AAC is written in stereo; PCM keeps the surround (test_pcm_delivery)
    with VideoWriter(out, fps=25, width=64, height=48, audio=wav) as w:
        for _ in range(25):
            w.write(np.zeros((48, 64, 3), np.uint8))
    stereo, rate = read_audio(out, rate=None, mono=False)
    assert stereo.shape[1] == 2 and abs(len(stereo) - 48000) <= 1024
    centre_rms = float(np.sqrt(np.mean(six[:, 2] ** 2)))
    # the centre goes to both sides at -3 dB (it would be lost by keeping the first two channels)
    assert np.sqrt(np.mean(stereo[1000:-1000] ** 2, axis=0)) == pytest.approx([centre_rms * 0.7071] * 2, rel=0.1)


def test_vfr_passthrough_is_constant_rate(clips, tmp_path, need_ffmpeg):
    from tests.media.conftest import level

    out = transcode_passthrough(clips["vfr"], tmp_path / "cfr.mp4")
    v = _video_stream(ffprobe(out))
    assert int(v["nb_frames"]) == 20 and Fraction(v["r_frame_rate"]) == 25
    info = probe(out)
    assert not info.is_vfr and info.n_frames == 20
    pts = np.array(clips["vfr_pts"])
    expected = [int(np.flatnonzero(pts <= 40 * t + 10)[-1]) for t in range(20)]
    got = [int(round((float(rgb.mean()) - level(0)) / (level(1) - level(0)))) for _, rgb in iter_frames(out)]
    assert got == expected
