"""Production-sized pictures: the export reads retrieved frames once, and a 1080p shot changes only the mouth."""

from __future__ import annotations

import numpy as np
import pytest

from tests.conftest import require
from vdub_studio.bench.placed import make_placed_clip
from vdub_studio.core.project import Project
from vdub_studio.media import iter_frames
from vdub_studio.pipeline.dub import analyse, build_renderer

pytestmark = pytest.mark.integration


def _renderer(folder, target, dubber, script=None):
    proj = Project.create(folder, target, dubber, script=script)
    res = analyse(proj)
    return proj, build_renderer(proj, target=res["target_track"], motion=res["motion"])


def test_prepared_export_renders_the_same_frames_from_disk_without_reading_any_frame_again(testdata, tmp_path):
    target = require(testdata / "video" / "grid_bbaf2n.mpg")
    dubber = require(testdata / "video" / "grid_pwij3p.mpg")
    proj, plain = _renderer(tmp_path / "p.vdub", target, dubber, "place white in j three please")
    try:
        expected = [plain.render(t, rgb).frame for t, rgb in iter_frames(proj.target_path())]
    finally:
        plain.close()
    # a cache far smaller than what is read: the prepared frames wait on disk, not in memory
    cap = 1 << 20
    prepared = build_renderer(proj, cache_bytes=cap)
    try:
        n_read = prepared.prepare()
        assert n_read > 0
        assert prepared.memory_bytes <= cap < n_read * 100_000
        reads = []
        original = prepared._reader.frame
        prepared._reader.frame = lambda j: reads.append(j) or original(j)
        got = [prepared.render(t, rgb).frame for t, rgb in iter_frames(proj.target_path())]
    finally:
        prepared.close()
    assert reads == []  # every retrieved frame's detail and interior came from the forward pass
    assert prepared.memory_bytes <= cap
    assert len(got) == len(expected)
    for a, b in zip(got, expected):
        np.testing.assert_array_equal(a, b)
    # a re-render of the analysed shot finds what the pass read in the project's cache: no pass, no read
    again = build_renderer(proj, cache_bytes=cap)
    try:
        again._reader.frame = lambda j: reads.append(j) or original(j)
        assert again.prepare() == 0
        got = [again.render(t, rgb).frame for t, rgb in iter_frames(proj.target_path())]
    finally:
        again.close()
    assert reads == []
    for a, b in zip(got, expected):
        np.testing.assert_array_equal(a, b)


def test_a_1080p_shot_changes_only_pixels_inside_the_mouths_box(testdata, tmp_path):
    clip = require(testdata / "video" / "sadtalker_WDA_KatieHill_000.mp4")
    dubber = require(testdata / "video" / "sadtalker_WDA_AlexandriaOcasioCortez_000.mp4")
    shot = make_placed_clip(clip, tmp_path / "shot.mp4", seconds=2.0)
    proj, renderer = _renderer(tmp_path / "hd.vdub", shot, dubber)
    changed = 0
    try:
        renderer.prepare()
        for t, rgb in iter_frames(shot):
            out = renderer.render(t, rgb)
            if out.roi is None:
                np.testing.assert_array_equal(out.frame, rgb)
                continue
            changed += 1
            x0, y0, x1, y1 = out.roi
            assert (x1 - x0) * (y1 - y0) < 0.1 * rgb.shape[0] * rgb.shape[1]  # the box follows the mouth
            region = out.change_region
            np.testing.assert_array_equal(out.frame[~region], rgb[~region])
            ys, xs = np.nonzero(np.any(out.frame != rgb, axis=2))
            if ys.size:  # what changed lies on the placed face clip (the chin's warp may reach a few px past it)
                assert 606 <= xs.min() and xs.max() < 1314 and 186 <= ys.min() and ys.max() < 894
    finally:
        renderer.close()
    assert changed > 10
