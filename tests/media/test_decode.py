"""Decoding: packed arrays at odd widths, the VFR timeline, random access, rotation."""

from __future__ import annotations

import subprocess
from fractions import Fraction

import av
import numpy as np
import pytest

from tests.media.conftest import gradient, level, write_clip
from vdub_studio.core.errors import Cancelled, MediaError
from vdub_studio.core.progress import Progress
from vdub_studio.media import VideoReader, frame_to_rgb, iter_frames, timeline_mapping
from vdub_studio.media.probe import video_index


def test_odd_width_frames_are_packed_and_correct(clips):
    frames = list(iter_frames(clips["odd"]))
    assert [t for t, _ in frames] == list(range(12))
    for t, rgb in frames:
        assert rgb.shape == (288, 360, 3) and rgb.dtype == np.uint8
        assert rgb.flags.c_contiguous and rgb.strides == (360 * 3, 3, 1)
        err = np.abs(rgb.astype(int) - gradient(360, 288, t).astype(int))
        assert err.mean() < 2.0 and np.percentile(err, 99) <= 8


def test_pyav_pads_rows_at_360_px_and_we_do_not(clips):
    with av.open(str(clips["odd"])) as c:
        frame = next(c.decode(video=0))
        raw = frame.to_ndarray(format="rgb24")
        ours = frame_to_rgb(frame)
    assert not raw.flags.c_contiguous  # the trap this module exists to avoid
    assert ours.flags.c_contiguous
    np.testing.assert_array_equal(ours, raw)


def test_vfr_clip_on_constant_timeline(clips):
    pts = np.array(clips["vfr_pts"])
    mapping = timeline_mapping(clips["vfr"])
    # nearest earlier source frame at each 40 ms grid point
    expected = [int(np.flatnonzero(pts <= 40 * t + 10)[-1]) for t in range(20)]
    assert mapping.tolist() == expected
    assert mapping.tolist()[6:13] == [7, 9, 10, 11, 11, 12, 12]  # drops in the burst, duplicates in the gap
    assert not mapping.flags.writeable
    seen = []
    for t, rgb in iter_frames(clips["vfr"]):
        seen.append(int(round((float(rgb.mean()) - 16) / 10)))
        assert rgb.flags.writeable and rgb.flags.c_contiguous
    assert seen == expected


def test_vfr_clip_on_another_rate(clips):
    mapping = timeline_mapping(clips["vfr"], fps=10)
    pts = np.array(clips["vfr_pts"])
    assert len(mapping) == 8
    assert mapping.tolist() == [int(np.flatnonzero(pts <= 100 * t + 25)[-1]) for t in range(8)]


def test_duplicated_frames_are_independent_arrays(clips):
    frames = dict(iter_frames(clips["vfr"]))
    frames[8][:] = 0  # timeline frames 8 and 9 show the same source frame
    assert frames[9].mean() == pytest.approx(level(11), abs=3)


def test_start_stop(clips):
    got = list(iter_frames(clips["odd"], start=5, stop=8))
    assert [t for t, _ in got] == [5, 6, 7]
    ref = dict(iter_frames(clips["odd"]))
    for t, rgb in got:
        np.testing.assert_array_equal(rgb, ref[t])
    with pytest.raises(ValueError):
        list(iter_frames(clips["odd"], start=9, stop=3))


def test_reader_random_access_matches_sequential(tmp_path):
    # a short GOP with B-frames, so that seeks land on several keyframes
    clip = write_clip(tmp_path / "gop.mp4", n=60, gop=8, preset="medium",
                      frame_fn=lambda k: np.full((48, 64, 3), 4 * k, np.uint8))
    assert video_index(clip).keyframe.sum() >= 7
    ref = dict(iter_frames(clip))
    assert [round(float(ref[t].mean()) / 4) for t in range(60)] == list(range(60))
    with VideoReader(clip, cache_size=4) as reader:
        assert len(reader) == 60 and reader.shape == (48, 64, 3)
        for t in [59, 3, 30, 31, 32, 0, 45, 44, 10, 58, 1]:
            rgb = reader.frame(t)
            np.testing.assert_array_equal(rgb, ref[t])
            assert rgb.flags.c_contiguous and not rgb.flags.writeable
        assert reader.frame(44) is reader.frame(44)  # cached
        with pytest.raises(IndexError):
            reader.frame(60)
        assert [float(f.mean()) for f in reader] == pytest.approx([float(ref[t].mean()) for t in range(60)])
    with pytest.raises(ValueError, match="closed"):
        reader.frame(0)


def test_reader_maps_vfr(clips):
    with VideoReader(clips["vfr"]) as reader:
        assert reader.mapping.tolist() == timeline_mapping(clips["vfr"]).tolist()
        assert reader.frame(10).mean() == pytest.approx(level(11), abs=3)
        assert reader.frame(6).mean() == pytest.approx(level(7), abs=3)


def test_rotation_applied_like_ffmpeg(clips, need_ffmpeg):
    (_, ours), *_ = iter_frames(clips["rotated"])
    assert ours.shape == (64, 48, 3) and ours.flags.c_contiguous
    raw = subprocess.run(
        ["ffmpeg", "-v", "error", "-i", str(clips["rotated"]), "-frames:v", "1", "-f", "rawvideo",
         "-pix_fmt", "rgb24", "-"], check=True, capture_output=True,
    ).stdout
    theirs = np.frombuffer(raw, np.uint8).reshape(ours.shape)
    assert np.abs(ours.astype(int) - theirs.astype(int)).mean() < 4
    (_, coded), *_ = iter_frames(clips["rotated"], rotate=False)
    assert coded.shape == (48, 64, 3)


def test_progress_and_cancel(clips):
    seen = []
    list(iter_frames(clips["odd"], progress=Progress(lambda f, m: seen.append(f))))
    assert seen[0] == 0.0 and seen[-1] == 1.0 and seen == sorted(seen)
    progress = Progress()
    it = iter_frames(clips["odd"], progress=progress)
    next(it)
    progress.cancel()
    with pytest.raises(Cancelled):
        next(it)


@pytest.mark.parametrize("name", ["text", "noise"])
def test_bad_input(clips, name):
    with pytest.raises(MediaError):
        list(iter_frames(clips[name]))
    with pytest.raises(MediaError):
        VideoReader(clips[name])


def test_missing_input():
    with pytest.raises(MediaError, match="not found"):
        next(iter_frames("/nonexistent/clip.mp4"))


def test_fps_must_be_positive(clips):
    with pytest.raises(ValueError):
        VideoReader(clips["odd"], fps=Fraction(0))


def test_edit_list_cut_clip_matches_ffmpeg(tmp_path, need_ffmpeg):
    """A stream copy cut mid-GOP keeps leading frames that an edit list hides."""
    src, cut = tmp_path / "src.mp4", tmp_path / "cut.mp4"
    subprocess.run(["ffmpeg", "-v", "error", "-f", "lavfi", "-i", "testsrc2=size=64x48:rate=25:duration=4",
                    "-c:v", "libx264", "-g", "50", "-preset", "ultrafast", str(src)], check=True)
    subprocess.run(["ffmpeg", "-v", "error", "-ss", "1.0", "-i", str(src), "-c", "copy", str(cut)], check=True)
    from vdub_studio.media import probe

    info = probe(cut)
    assert info.n_frames == 75 and info.duration == pytest.approx(3.0)
    raw = subprocess.run(["ffmpeg", "-v", "error", "-i", str(cut), "-f", "rawvideo", "-pix_fmt", "rgb24", "-"],
                         check=True, capture_output=True).stdout
    theirs = np.frombuffer(raw, np.uint8).reshape(-1, 48, 64, 3)
    assert len(theirs) == 75
    ours = [rgb for _, rgb in iter_frames(cut)]
    assert len(ours) == 75
    assert max(np.abs(a.astype(int) - b.astype(int)).mean() for a, b in zip(ours, theirs)) < 1.0
    with VideoReader(cut) as reader:
        for t in (60, 0, 30, 74):
            assert np.abs(reader.frame(t).astype(int) - theirs[t].astype(int)).mean() < 1.0


def test_reader_serves_several_threads(tmp_path):
    import threading

    clip = write_clip(tmp_path / "t.mp4", n=40, gop=5, frame_fn=lambda k: np.full((48, 64, 3), 5 * k, np.uint8))
    ref = {t: float(rgb.mean()) for t, rgb in iter_frames(clip)}
    errors = []
    with VideoReader(clip, cache_size=2) as reader:
        def worker(order):
            try:
                for t in order:
                    assert float(reader.frame(t).mean()) == ref[t]
            except Exception as exc:  # noqa: BLE001 - reported below
                errors.append(exc)
        threads = [threading.Thread(target=worker, args=(list(range(40))[::step],)) for step in (1, -1, 3, -7)]
        for th in threads:
            th.start()
        for th in threads:
            th.join()
    assert errors == []
