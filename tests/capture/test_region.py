"""The geometry of region tracking (capture.region): where the square goes, and the matrices' camera."""

from __future__ import annotations

import numpy as np

from vdub_studio.capture.camera import project_tracker
from vdub_studio.capture.region import MARGIN, frame_transform, place_square, refit_translation


def _pose(yaw=0.2, t=(1.5, -2.0, -45.0)):
    c, s = np.cos(yaw), np.sin(yaw)
    m = np.eye(4)
    m[:3, :3] = [[c, 0, s], [0, 1, 0], [-s, 0, c]]
    m[:3, 3] = t
    return m


def _points(n=60, seed=1):
    return np.random.default_rng(seed).normal(0, 5, (n, 3))


def test_the_square_is_even_centred_inside_the_frame_and_bounded():
    x0, y0, side = place_square(np.array([900.0, 400.0, 1200.0, 700.0]), 1920, 1080)
    assert side == round(MARGIN * 300) & ~1 and x0 % 2 == 0 and y0 % 2 == 0
    assert abs(x0 + side / 2 - 1050) <= 2 and abs(y0 + side / 2 - 550) <= 2
    # at the frame's edge it moves inside; larger than the frame it is the frame's shorter side
    assert place_square(np.array([0.0, 0.0, 100.0, 100.0]), 1920, 1080)[:2] == (0, 0)
    x0, y0, side = place_square(np.array([1800.0, 1000.0, 1919.0, 1079.0]), 1920, 1080)
    assert x0 + side <= 1920 and y0 + side <= 1080
    assert place_square(np.array([10.0, 10.0, 350.0, 280.0]), 360, 288) == (36, 0, 288)   # (the tracker gives such a frame whole)


def test_frame_transform_keeps_the_origin_pixel_the_scale_and_the_rotation():
    m = _pose()
    x0, y0, side, w, h = 700, 200, 600, 1920, 1080
    pts = np.zeros((1, 3))
    crop_px = project_tracker(pts, m[None], side, side)[0, 0]
    f = frame_transform(m, x0, y0, side, w, h)
    frame_px = project_tracker(pts, f[None], w, h)[0, 0]
    np.testing.assert_allclose(frame_px, crop_px + [x0, y0], atol=1e-3)
    np.testing.assert_allclose(f[:3, :3], m[:3, :3], atol=1e-6)
    # a small offset from the origin moves the same number of frame pixels as crop pixels
    d = np.array([[1.0, 0.0, 0.0]])
    step_crop = project_tracker(d, m[None], side, side)[0, 0] - crop_px
    step_frame = project_tracker(d, f[None], w, h)[0, 0] - frame_px
    np.testing.assert_allclose(step_frame, step_crop, rtol=0.01, atol=0.25)   # perspective differs a little


def test_refit_translation_recovers_the_pose_that_projects_onto_the_pixels():
    m = _pose()
    pts = _points()
    px = project_tracker(pts, m[None], 1920, 1080)[0]
    start = m.copy()
    start[:3, 3] += [2.0, -1.0, 6.0]
    got = refit_translation(start, px, pts, np.ones(len(pts)), 1920, 1080)
    np.testing.assert_allclose(got[:3, 3], m[:3, 3], rtol=1e-4, atol=1e-3)
    np.testing.assert_allclose(got[:3, :3], m[:3, :3], atol=1e-6)
    # a degenerate fit keeps the estimate
    bad = px.copy()
    bad[0, 0] = np.nan
    np.testing.assert_array_equal(refit_translation(start, bad, pts, np.ones(len(pts)), 1920, 1080),
                                  start.astype(np.float32))
