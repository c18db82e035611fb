"""Small RGB pictures for analysis taken from decoded YUV frames (media.analysis)."""

from __future__ import annotations

import av
import cv2
import numpy as np
import pytest

from vdub_studio.media.analysis import frame_size, resized, shrunk, square_crop
from vdub_studio.media.decode import frame_to_rgb


def _yuv(w=640, h=360, fmt="yuv420p", seed=0):
    rng = np.random.default_rng(seed)
    coarse = rng.integers(0, 256, (h // 8 + 1, w // 8 + 1, 3), dtype=np.uint8)
    rgb = np.ascontiguousarray(cv2.resize(coarse, (w, h), interpolation=cv2.INTER_CUBIC))   # smooth, as pictures are
    return av.VideoFrame.from_ndarray(rgb, format="rgb24").reformat(format=fmt)


@pytest.mark.parametrize("fmt", ["yuv420p", "yuv422p", "yuv444p", "yuv420p10le"])
def test_an_unscaled_square_is_the_whole_frame_conversion_cut(fmt):
    frame = _yuv(fmt=fmt)
    whole = frame_to_rgb(frame)
    crop = square_crop(frame, 100, 40, 200, 200)
    assert crop.dtype == np.uint8 and crop.shape == (200, 200, 3) and crop.flags.c_contiguous
    if fmt.endswith("10le"):
        # swscale interpolates 10-bit chroma from its neighbours, which the square's edge rows lack
        np.testing.assert_array_equal(crop[2:-2, 2:-2], whole[42:238, 102:298])
    else:
        np.testing.assert_array_equal(crop, whole[40:240, 100:300])


def _real(testdata, fmt="yuv420p"):
    """A frame of the shared 512 x 512 clip scaled to 1024 x 1024 in a 1920 x 1080 frame (a real picture:
    chroma is smooth, as in footage, unlike random test patterns)."""
    from tests.conftest import require
    from vdub_studio.media import iter_frames

    _, rgb = next(iter_frames(require(testdata / "video" / "sadtalker_WDA_KatieHill_000.mp4"), start=10, stop=11))
    big = np.zeros((1080, 1920, 3), np.uint8)
    big[28:1052, 448:1472] = cv2.resize(rgb, (1024, 1024), interpolation=cv2.INTER_CUBIC)[:1024, :1024]
    return av.VideoFrame.from_ndarray(big, format="rgb24").reformat(format=fmt)


@pytest.mark.integration
def test_a_scaled_square_matches_the_rgb_path(testdata):
    frame = _real(testdata)
    whole = frame_to_rgb(frame)
    a = square_crop(frame, 600, 140, 300, 150)
    b = square_crop(whole, 600, 140, 300, 150)
    assert a.shape == b.shape == (150, 150, 3)
    assert np.abs(a.astype(int) - b).mean() < 1.5


@pytest.mark.parametrize("fmt", ["yuv420p", "yuv422p", "yuv444p", "yuv420p10le", "yuvj420p"])
def test_a_square_halved_by_planes_is_the_exact_conversion_averaged(fmt):
    """A side that is the output's times a power of two takes no swscale pass: each plane is averaged over
    2 x 2 blocks and the small planes are converted with the frame's matrix (here checked against the
    standard's formula applied to the planes averaged in floating point)."""
    from vdub_studio.media.analysis import yuv_matrix
    from vdub_studio.media.planes import chroma_shift, plane_arrays

    frame = _yuv(fmt=fmt)
    frame.colorspace = 1   # BT.709
    got = square_crop(frame, 64, 40, 256, 64)
    assert got.shape == (64, 64, 3) and got.dtype == np.uint8 and got.flags.c_contiguous
    planes = [p.astype(np.float64) for p in plane_arrays(frame)]
    sx, sy = chroma_shift(fmt)
    y = planes[0][40:296, 64:320].reshape(64, 4, 64, 4).mean(axis=(1, 3))
    chroma = [p[40 >> sy:296 >> sy, 64 >> sx:320 >> sx].reshape(64, 4 >> sy, 64, 4 >> sx).mean(axis=(1, 3))
              for p in planes[1:3]]
    bits = 10 if fmt.endswith("10le") else 8
    m = yuv_matrix(1, fmt.startswith("yuvj"), bits)
    want = np.clip(np.stack([y, *chroma, np.ones_like(y)], axis=-1) @ m.T, 0, 255)
    # OpenCV rounds each 2 x 2 average (twice here; a chroma step weighs up to 1.9 in R or B) and the
    # transform rounds the result; a wrong matrix or range is tens of levels off
    assert np.abs(got - want).max() < 4.0 and np.abs(got - want).mean() < 1.0   # measured 2.5-3.6, 0.4-0.83


def test_an_odd_square_on_a_subsampled_frame_still_reads_right():
    frame = _yuv()
    np.testing.assert_array_equal(square_crop(frame, 101, 41, 99, 99), frame_to_rgb(frame)[41:140, 101:200])


def test_a_square_outside_the_frame_is_refused():
    with pytest.raises(ValueError, match="not inside"):
        square_crop(_yuv(), 500, 0, 200, 100)


def test_shrunk_and_resized_bound_the_size():
    frame = _yuv(1920, 1080)
    small, scale = shrunk(frame, 640)
    assert small.shape == (360, 640, 3) and scale == pytest.approx(1 / 3)
    assert frame_size(frame) == (1920, 1080) and frame_size(small) == (640, 360)
    same, s = shrunk(_yuv(320, 240), 640)
    assert same.shape == (240, 320, 3) and s == 1.0
    assert resized(frame, 274, 154).shape == (154, 274, 3)
    np.testing.assert_array_equal(resized(frame, 1920, 1080), frame_to_rgb(frame))


@pytest.mark.parametrize("fmt", ["yuv420p", "yuv422p10le", "rgb24"])
def test_a_box_reader_reads_what_the_whole_conversion_holds(fmt):
    from vdub_studio.media.analysis import as_rgb, box_reader

    frame = _yuv(fmt=fmt)
    whole = frame_to_rgb(frame)
    read = box_reader(frame)
    for box in [(101, 41, 200, 140), (0, 0, 64, 64), (600, 300, 640, 360)]:
        x0, y0, x1, y1 = box
        np.testing.assert_array_equal(read(box), whole[y0:y1, x0:x1])
    np.testing.assert_array_equal(as_rgb(frame), whole)
    np.testing.assert_array_equal(box_reader(whole)((5, 6, 50, 60)), whole[6:60, 5:50])


@pytest.mark.integration
@pytest.mark.parametrize("fmt", ["yuv420p", "yuv422p10le"])
def test_a_large_square_is_shrunk_by_plane_first_and_still_matches_the_area_filter(testdata, fmt):
    frame = _real(testdata, fmt)
    whole = frame_to_rgb(frame)
    for x0, y0, side in [(500, 30, 1024), (448, 28, 1052), (600, 100, 800)]:
        got = square_crop(frame, x0, y0, side, 256)
        want = square_crop(whole, x0, y0, side, 256)   # OpenCV's area filter on the converted frame
        assert got.shape == (256, 256, 3)
        diff = got.astype(int) - want
        # 1024 -> 256 is halved twice and converted with the exact matrix, rounded to nearest; swscale's
        # converter truncates (0.5-1.3 levels lower than the formula), so it is about 1.5 levels brighter
        assert np.abs(diff).mean() < (2.0 if side == 1024 else 1.5) and abs(diff.mean()) < 2.0
    small, _ = shrunk(frame, 640)
    assert np.abs(small.astype(int) - shrunk(whole, 640)[0]).mean() < 1.5
