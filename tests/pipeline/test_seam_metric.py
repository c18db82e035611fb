"""The seam figure of the quality bench (``seam_step`` / ``SeamMeter``) on synthetic mouths."""

import cv2
import numpy as np
import pytest

from vdub_studio.pipeline.metrics import SeamMeter, seam_step

LIP = (180, 60, 70)
INNER = (60, 20, 25)


def _ellipse(cx=64.0, cy=48.0, ax=30.0, ay=8.0, n=20):
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.stack([cx + ax * np.cos(a), cy + ay * np.sin(a)], axis=1)


def _mouth(poly, *, line=None, supersample=8):
    """Lips around an anti-aliased opening; ``line`` draws a 1 px ring of that colour on the edge."""
    h, w = 96, 128
    fine = np.zeros((h * supersample, w * supersample), np.uint8)
    q = ((poly + 0.5) * supersample - 0.5) * 16
    cv2.fillPoly(fine, [np.round(q).astype(np.int32)], 1, lineType=cv2.LINE_8, shift=4)
    cov = fine.reshape(h, supersample, w, supersample).mean(axis=(1, 3))[..., None]
    img = (1 - cov) * np.array(LIP, float) + cov * np.array(INNER, float)
    if line is not None:
        ring = np.zeros((h, w), np.uint8)
        cv2.polylines(ring, [np.round(poly * 16).astype(np.int32)], True, 1, thickness=1, shift=4)
        img[ring > 0] = line
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)


def test_clean_edge_step_is_the_luma_difference():
    poly = _ellipse()
    step = seam_step(_mouth(poly), poly)
    lum = lambda c: 0.299 * c[0] + 0.587 * c[1] + 0.114 * c[2]  # noqa: E731
    assert step == pytest.approx(lum(LIP) - lum(INNER), rel=0.05)


def test_a_line_along_the_edge_raises_the_ratio_and_the_same_picture_gives_one():
    poly = _ellipse()
    clean = _mouth(poly)
    for line in ((10, 5, 5), (240, 230, 230)):  # a dark and a light seam
        m = SeamMeter()
        m.add(_mouth(poly, line=line), poly, clean, poly)
        assert m.ratio > 1.3, line
    same = SeamMeter()
    for shift in (0.0, 0.3, 0.7):
        p = poly + [shift, 0.5 * shift]
        img = _mouth(p)
        same.add(img, p, img, p)
    assert same.ratio == pytest.approx(1.0)


def test_a_contour_off_the_edge_by_the_trackers_error_still_sees_the_step():
    poly = _ellipse()
    img = _mouth(poly)
    assert seam_step(img, poly + [0.0, 0.7]) == pytest.approx(seam_step(img, poly), rel=0.06)
    assert seam_step(img, poly + [0.0, 1.0]) == pytest.approx(seam_step(img, poly), rel=0.2)


def test_unmeasurable_input_gives_nan_and_is_skipped():
    img = _mouth(_ellipse())
    assert np.isnan(seam_step(img, np.full((20, 2), 5.0)))  # no length
    assert np.isnan(seam_step(img, _ellipse() + 1000))  # outside the frame
    m = SeamMeter()
    m.add(img, None, img, _ellipse())
    assert np.isnan(m.ratio) and not m.composite
