"""The inner-lip seam: sub-pixel coverage, the lips' rim, and the blend of lips and interior."""

import numpy as np
import pytest

from vdub_studio.render.seam import blend_opening, extend_lips, polygon_coverage, settle_rim


def test_coverage_is_the_area_inside_the_polygon():
    rng = np.random.default_rng(3)
    for _ in range(5):
        c = rng.uniform(20, 40, 2)
        a = np.linspace(0, 2 * np.pi, 40, endpoint=False)
        rx, ry = rng.uniform(5, 15), rng.uniform(0.6, 6)
        poly = np.stack([c[0] + rx * np.cos(a), c[1] + ry * np.sin(a)], axis=1)
        cov = polygon_coverage(poly, (64, 64))
        area = 0.5 * abs(np.dot(poly[:, 0], np.roll(poly[:, 1], -1)) - np.dot(poly[:, 1], np.roll(poly[:, 0], -1)))
        assert cov.sum() == pytest.approx(area, rel=0.03)
        assert cov.min() >= 0 and cov.max() <= 1


def test_coverage_moves_smoothly_with_a_sub_pixel_shift():
    base = np.array([[10.0, 10.0], [30.0, 10.0], [30.0, 14.2], [10.0, 14.2]])
    rows = [polygon_coverage(base + [0, dy], (32, 40))[:, 20] for dy in np.linspace(0, 1, 5)]
    centroid = [float((r * np.arange(32)).sum() / r.sum()) for r in rows]
    # no stair steps: the edge follows the polygon in steps of 1/8 px
    assert np.allclose(np.diff(centroid), 0.25, atol=0.07)


def test_a_slit_thinner_than_a_pixel_is_a_faint_line():
    slit = np.array([[5.0, 8.1], [25.0, 8.1], [25.0, 8.4], [5.0, 8.4]])
    cov = polygon_coverage(slit, (16, 32))
    assert 0.2 < cov[8, 15] < 0.45 and cov[:, 15].sum() == pytest.approx(0.3, abs=0.07)  # 1/8 px quantised


def _rim_case(rim_value, interior_value):
    h, w = 20, 30
    lips = np.zeros((h, w), bool); lips[:10] = True
    hole = np.zeros((h, w), bool); hole[10:14] = True
    col = np.zeros((h, w, 3), np.float32); col[:10] = 0.6
    col[9] = rim_value  # the lips' last row
    inner = np.full((h, w, 3), interior_value, np.float32)
    return settle_rim(col, lips, hole, inner, hole, rim_px=1.0), col


def test_settle_removes_a_line_darker_or_lighter_than_both_sides():
    out, col = _rim_case(0.05, 0.3)  # a dark line between the lips (0.6) and a mid interior (0.3)
    assert np.allclose(out[9, 5:25], 0.3, atol=1e-4)
    out, _ = _rim_case(0.95, 0.3)  # a light line (old teeth)
    assert np.allclose(out[9, 5:25], 0.6, atol=0.02)
    assert np.array_equal(out[:8], col[:8])  # the lips beyond the rim are untouched


def test_settle_keeps_an_edge_that_darkens_towards_a_dark_mouth():
    out, col = _rim_case(0.4, 0.1)  # between the lips (0.6) and the interior (0.1): a real edge
    assert np.array_equal(out, col)


def test_extend_carries_lip_colour_into_the_openings_edge_only():
    lips = np.zeros((12, 4), bool); lips[:4] = True
    col = np.zeros((12, 4, 3), np.float32); col[:4] = (0.7, 0.2, 0.25)
    out, known = extend_lips(col, lips, ~lips)
    assert np.allclose(out[4:6], (0.7, 0.2, 0.25), atol=1e-5) and known[4:6].all()
    assert not known[9:].any()


def test_blend_mixes_by_coverage_and_falls_back_to_the_known_side():
    lip = np.full((1, 4, 3), 0.8, np.float32)
    inner = np.full((1, 4, 3), 0.2, np.float32)
    cov = np.array([[0.5, 0.5, 0.5, 0.0]], np.float32)
    lk = np.array([[True, False, True, True]])
    ik = np.array([[True, True, False, False]])
    out, drawn = blend_opening(lip, inner, cov, lk, ik)
    assert out[0, :, 0].tolist() == pytest.approx([0.5, 0.2, 0.8, 0.8])
    assert drawn.tolist() == [[True, True, True, True]]
