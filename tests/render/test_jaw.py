"""Jaw warp: exact at the contour, identity outside its support, no fold-over."""

from __future__ import annotations

import numpy as np
import pytest

from vdub_studio.core.face_geometry import JAW_CONTOUR
from vdub_studio.render.jaw import apply_warp, jaw_warp_field


def jaw(cx=80.0, cy=70.0, rx=45.0, ry=35.0, k=13):
    ang = np.linspace(0.15 * np.pi, 0.85 * np.pi, k)  # lower half of an ellipse (y down)
    return np.column_stack([cx + rx * np.cos(ang), cy + ry * np.sin(ang)])


def test_contour_has_thirteen_lower_face_oval_landmarks():
    assert len(JAW_CONTOUR) == 13 and 152 in JAW_CONTOUR


def test_field_is_exact_at_contour_points_and_identity_outside_support():
    h, w = 160, 170
    orig = jaw()
    new = jaw(ry=28.0)  # the chin comes up by 7 px
    mx, my, sup = jaw_warp_field(orig, new, width=w, height=h, falloff_px=40)
    gy, gx = np.mgrid[0:h, 0:w]
    np.testing.assert_array_equal(mx[~sup], gx[~sup])
    np.testing.assert_array_equal(my[~sup], gy[~sup])
    # at the new contour (integer-rounded to sample the maps) the map returns the original contour
    for (ox, oy), (nx, ny) in zip(orig, new):
        c, r = int(round(nx)), int(round(ny))
        assert abs(mx[r, c] - (ox + c - nx)) < 0.35
        assert abs(my[r, c] - (oy + r - ny)) < 0.35
    # the support stays within the kernel radius of the new contour and does not reach the far frame
    dist = np.min(np.hypot(gx[..., None] - new[:, 0], gy[..., None] - new[:, 1]), axis=2)
    assert sup.any() and np.all(dist[sup] <= 40 + 1)
    assert not sup[:20].any()
    # no fold-over: the Jacobian determinant of the map stays positive
    jx = np.gradient(mx.astype(float))
    jy = np.gradient(my.astype(float))
    det = jx[1] * jy[0] - jx[0] * jy[1]
    assert det.min() > 0.2


def test_warp_moves_features_on_the_contour_to_their_targets():
    h, w = 160, 170
    orig, new = jaw(), jaw(cy=76.0, ry=30.0)
    yy, xx = np.mgrid[0:h, 0:w]
    frame = np.zeros((h, w, 3), np.uint8)
    i = 6  # the chin point
    frame[..., 1] = np.round(255 * np.exp(-((xx - orig[i, 0]) ** 2 + (yy - orig[i, 1]) ** 2) / 8.0))
    keep = frame.copy()
    mx, my, sup = jaw_warp_field(orig, new, width=w, height=h, falloff_px=50)
    out = apply_warp(frame, mx, my, sup)
    np.testing.assert_array_equal(frame, keep)
    r, c = np.unravel_index(np.argmax(out[..., 1]), (h, w))
    assert abs(c - new[i, 0]) <= 1 and abs(r - new[i, 1]) <= 1
    np.testing.assert_array_equal(out[~sup], frame[~sup])


def test_random_frames_are_bit_identical_outside_the_support():
    rng = np.random.default_rng(4)
    h, w = 150, 170
    frame = rng.integers(0, 256, (h, w, 3), dtype=np.uint8)
    orig = jaw()
    new = orig + rng.normal(0, 3, orig.shape)
    mx, my, sup = jaw_warp_field(orig, new, width=w, height=h, falloff_px=30)
    out = apply_warp(frame, mx, my, sup)
    assert (out[sup] != frame[sup]).any()
    np.testing.assert_array_equal(out[~sup], frame[~sup])


def test_unchanged_contour_gives_an_empty_support():
    mx, my, sup = jaw_warp_field(jaw(), jaw(), width=100, height=100, falloff_px=20)
    assert not sup.any()
    frame = np.arange(100 * 100 * 3, dtype=np.uint32).reshape(100, 100, 3).astype(np.uint8)
    np.testing.assert_array_equal(apply_warp(frame, mx, my, sup), frame)


def test_rejects_bad_contours():
    with pytest.raises(ValueError, match="shape"):
        jaw_warp_field(np.zeros((3, 2)), np.zeros((4, 2)), width=10, height=10, falloff_px=5)
    with pytest.raises(ValueError, match="falloff"):
        jaw_warp_field(np.zeros((3, 2)), np.ones((3, 2)), width=10, height=10, falloff_px=0)
