"""Editing decoded frames by box: reads match the whole-frame conversion, writes touch only what changed."""

from __future__ import annotations

import av
import numpy as np
import pytest

from vdub_studio.media.decode import frame_to_rgb
from vdub_studio.media.planes import aligned_box, copy_frame, plane_arrays, read_box, write_box


def _frame(fmt: str, w: int = 96, h: int = 64, seed: int = 0) -> av.VideoFrame:
    rng = np.random.default_rng(seed)
    rgb = rng.integers(30, 220, (h, w, 3), dtype=np.uint8)
    rgb = np.ascontiguousarray(np.repeat(np.repeat(rgb[::4, ::4], 4, 0), 4, 1)[:h, :w])  # some structure
    return av.VideoFrame.from_ndarray(rgb, format="rgb24").reformat(format=fmt)


@pytest.mark.parametrize("fmt", ["yuv420p", "yuv422p10le", "yuv444p10le"])
def test_a_box_reads_the_pixels_the_whole_frame_conversion_gives(fmt):
    f = _frame(fmt)
    box = aligned_box((11, 7, 61, 43), fmt, f.width, f.height)
    x0, y0, x1, y1 = box
    got = read_box(f, box)
    if got.dtype == np.uint16:
        got = ((got.astype(np.uint32) * 255 + 32767) // 65535).astype(np.uint8)
    np.testing.assert_array_equal(got, frame_to_rgb(f)[y0:y1, x0:x1])


@pytest.mark.parametrize("fmt", ["yuv420p", "yuv422p10le"])
def test_writing_a_box_changes_only_the_changed_pixels_samples(fmt):
    f = _frame(fmt, seed=1)
    box = aligned_box((10, 8, 70, 50), fmt, f.width, f.height)
    before = [p.copy() for p in plane_arrays(f)]
    rgb = read_box(f, box)
    region = np.zeros(rgb.shape[:2], bool)
    region[10:30, 12:41] = True
    changed = region.copy()
    changed[10:12] = False  # inside the region but left as it was
    new = rgb.copy()
    new[changed] = (np.iinfo(rgb.dtype).max // 2)
    g = copy_frame(f)
    write_box(g, box, new, changed, region)
    after = plane_arrays(g)
    x0, y0 = box[:2]
    luma_changed = np.zeros(before[0].shape, bool)
    luma_changed[y0:y0 + rgb.shape[0], x0:x0 + rgb.shape[1]] = changed
    assert np.array_equal(after[0][~luma_changed], before[0][~luma_changed])
    assert not np.array_equal(after[0][luma_changed], before[0][luma_changed])
    # a pixel outside the region decodes exactly as before (its luma and chroma samples are untouched)
    outside = np.ones(before[0].shape, bool)
    outside[y0:y0 + rgb.shape[0], x0:x0 + rgb.shape[1]] = ~region
    outside[y0:y0 + rgb.shape[0], :x0] = True
    full_before, full_after = frame_to_rgb(f), frame_to_rgb(g)
    keep = np.ones(before[0].shape, bool)
    keep[y0:y0 + rgb.shape[0], x0:x0 + rgb.shape[1]] = ~region
    np.testing.assert_array_equal(full_after[keep], full_before[keep])
    # the written pixels read back as what was written (within the chroma subsampling of a flat patch)
    back = read_box(g, box)
    inner = np.zeros_like(changed)
    inner[14:28, 16:38] = True
    scale = 257 if back.dtype == np.uint16 else 1
    assert np.abs(back[inner].astype(int) - new[inner].astype(int)).max() <= 2 * scale
    assert f is not g and np.array_equal(plane_arrays(f)[0], before[0])  # the source frame is untouched


def test_aligned_box_grows_to_the_chroma_grid():
    assert aligned_box((3, 5, 10, 9), "yuv420p", 64, 48) == (2, 4, 10, 10)
    assert aligned_box((3, 5, 11, 9), "yuv422p10le", 64, 48) == (2, 5, 12, 9)
    assert aligned_box((3, 5, 11, 9), "yuv444p", 64, 48) == (3, 5, 11, 9)
    assert aligned_box((0, 0, 63, 47), "yuv420p", 63, 47) == (0, 0, 63, 47)
