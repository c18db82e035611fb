"""probe(): sizes, exact rates, VFR detection, rotation, audio streams, bad input."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest

from tests.media.conftest import write_clip, write_wav
from vdub_studio.core.errors import MediaError
from vdub_studio.media import MediaInfo, map_times, probe, snap_rate, timeline_mapping


def test_probe_constant_rate_clip(clips):
    info = probe(clips["odd"])
    assert isinstance(info, MediaInfo)
    assert (info.width, info.height) == (360, 288)
    assert info.fps == Fraction(25) and isinstance(info.fps, Fraction)
    assert info.average_rate == Fraction(25)
    assert not info.is_vfr
    assert info.n_frames == info.frame_count == 12
    assert info.timeline_frames == 12
    assert info.duration == pytest.approx(12 / 25)
    assert info.codec == "h264" and info.pix_fmt == "yuv420p"
    assert info.rotation == 0
    (a,) = info.audio
    assert (a.index, a.codec, a.sample_rate, a.channels) == (0, "aac", 44100, 2)
    assert a.duration == pytest.approx(0.48, abs=0.03)
    assert a.start_time == pytest.approx(0.0, abs=1e-3)
    with pytest.raises(AttributeError):
        info.width = 3  # frozen


def test_probe_reports_variable_frame_rate(clips):
    info = probe(clips["vfr"])
    assert info.is_vfr
    assert info.n_frames == 20
    assert info.fps == Fraction(25)  # the rate of the median interval (40 ms)
    assert info.average_rate == Fraction(19 * 1000, 760)
    assert info.duration == pytest.approx(0.8, abs=0.041)


def test_probe_two_audio_tracks(clips):
    info = probe(clips["tone"])
    assert [a.index for a in info.audio] == [0, 1]
    assert [a.stream_index for a in info.audio] == [1, 2]
    assert all(a.sample_rate == 16000 and a.channels == 1 for a in info.audio)


def test_probe_no_audio(clips):
    info = probe(clips["silent"])
    assert info.audio == () and not info.has_audio


def test_probe_rotation(clips):
    info = probe(clips["rotated"])
    assert info.rotation == 90
    assert (info.width, info.height) == (64, 48)
    assert info.display_size == (48, 64)


def test_probe_ms_timebase_29_97_is_not_vfr(tmp_path):
    # 29.97 fps stored with a millisecond time base: intervals of 33 and 34 ms
    pts = [round(k * 1001 / 30) for k in range(30)]
    info = probe(write_clip(tmp_path / "ntsc.mp4", pts_ms=pts, frame_fn=lambda k: np.zeros((48, 64, 3), np.uint8)))
    assert not info.is_vfr
    assert info.fps == Fraction(30000, 1001)
    np.testing.assert_array_equal(timeline_mapping(tmp_path / "ntsc.mp4"), np.arange(30))


def test_missing_file():
    with pytest.raises(MediaError, match="not found: .*nope.mp4"):
        probe("/nonexistent/nope.mp4")


@pytest.mark.parametrize("name", ["text", "noise"])
def test_non_media_file(clips, name):
    with pytest.raises(MediaError, match="not a media file"):
        probe(clips[name])


def test_folder_is_not_media(tmp_path):
    with pytest.raises(MediaError, match="folder"):
        probe(tmp_path)


def test_audio_only_file_has_no_video_stream(tmp_path):
    wav = write_wav(tmp_path / "a.wav", np.zeros(1600), 16000)
    with pytest.raises(MediaError, match="has no video stream"):
        probe(wav)


def test_probe_sees_a_rewritten_file(tmp_path):
    p = write_clip(tmp_path / "c.mp4", n=5)
    assert probe(p).n_frames == 5
    write_clip(tmp_path / "c.mp4", n=7)
    assert probe(p).n_frames == 7


def test_snap_rate():
    assert snap_rate(Fraction(2997, 100)) == Fraction(30000, 1001)
    assert snap_rate(Fraction(25)) == 25
    assert snap_rate(Fraction(31, 2)) == Fraction(31, 2)


def test_map_times_duplicates_and_drops():
    times = np.array([0.0, 0.04, 0.06, 0.08, 0.2])
    # timeline 25 fps: 0, .04, .08, .12, .16, .20
    assert map_times(times, Fraction(25), 6).tolist() == [0, 1, 3, 3, 3, 4]
    # a source timestamp slightly late (jitter) still counts for its frame
    assert map_times(np.array([0.0, 0.0405, 0.0801]), Fraction(25), 3).tolist() == [0, 1, 2]
    with pytest.raises(ValueError):
        map_times(np.array([0.1, 0.0]), Fraction(25), 2)


def test_ffmpeg_made_vfr_clip(tmp_path, need_ffmpeg):
    """1 s at 30 fps then 1 s at 15 fps, in Matroska (millisecond time base)."""
    import subprocess

    clip = tmp_path / "vfr.mkv"
    subprocess.run([
        "ffmpeg", "-v", "error", "-f", "lavfi", "-i", "testsrc2=size=64x48:rate=30:duration=1",
        "-f", "lavfi", "-i", "testsrc2=size=64x48:rate=15:duration=1",
        "-filter_complex", "[0:v][1:v]concat=n=2:v=1[v]", "-map", "[v]", "-fps_mode", "vfr",
        "-c:v", "libx264", "-preset", "ultrafast", str(clip),
    ], check=True)
    info = probe(clip)
    assert info.is_vfr and info.n_frames == 45
    assert info.fps == Fraction(30)  # the rate it mostly runs at
    assert info.duration == pytest.approx(2.0, abs=0.01) and info.timeline_frames == 60
    mapping = timeline_mapping(clip)
    assert mapping[:30].tolist() == list(range(30))
    assert mapping[30:].tolist() == [30 + i // 2 for i in range(30)]  # each 15 fps frame shown twice
