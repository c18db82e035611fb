"""The compiled kernels of the mouth's box give the NumPy code's values bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from vdub_studio.render import _fill_jit, interior_warp, jaw
from vdub_studio.render.interior_warp import fill_polygon, polygon_mask, ring_mask
from vdub_studio.render.seam import polygon_coverage

pytestmark = pytest.mark.skipif(not _fill_jit.HAVE_NUMBA, reason="numba is not installed: only the NumPy code runs")


def _polygons(rng, grid):
    for _ in range(80):
        n = int(rng.integers(3, 24))
        # star-shaped loops (mouths), self-crossing ones, and vertices on pixel centres / half pixels
        ang = np.sort(rng.uniform(0, 2 * np.pi, n)) if rng.random() < 0.7 else rng.uniform(0, 2 * np.pi, n)
        rad = rng.uniform(2, 14, n)
        p = np.column_stack([20 + rad * np.cos(ang), 15 + 0.6 * rad * np.sin(ang)])
        if grid:
            p = np.round(p * 2) / 2
        if rng.random() < 0.2:   # a horizontal edge
            p[1, 1] = p[0, 1]
        yield p


@pytest.mark.parametrize("grid", [False, True])
def test_compiled_polygon_fill_and_coverage_are_the_numpy_ones(monkeypatch, grid):
    rng = np.random.default_rng(11 + grid)
    for p in _polygons(rng, grid):
        monkeypatch.setattr(interior_warp, "USE_JIT", False)
        want = (fill_polygon(p, 40, 30), polygon_coverage(p, (30, 40)), polygon_mask(p, (30, 40), dilate_px=1),
                ring_mask(p, (30, 40), 1.0, 4.0))
        monkeypatch.setattr(interior_warp, "USE_JIT", True)
        got = (fill_polygon(p, 40, 30), polygon_coverage(p, (30, 40)), polygon_mask(p, (30, 40), dilate_px=1),
               ring_mask(p, (30, 40), 1.0, 4.0))
        for g, w in zip(got, want):
            assert g.dtype == w.dtype
            np.testing.assert_array_equal(g, w)


def test_compiled_jaw_maps_are_the_numpy_ones(monkeypatch):
    rng = np.random.default_rng(5)
    o = np.column_stack([np.linspace(40, 160, 17), 120 + 30 * np.sin(np.linspace(0, np.pi, 17))])
    for _ in range(20):
        n = o + rng.normal(0, 3.0, o.shape)
        falloff = float(rng.uniform(10, 60))
        monkeypatch.setattr(jaw, "USE_JIT", False)
        want = jaw.warp_box(o, n, width=200, height=190, falloff_px=falloff)
        monkeypatch.setattr(jaw, "USE_JIT", True)
        got = jaw.warp_box(o, n, width=200, height=190, falloff_px=falloff)
        assert got[0] == want[0]
        for g, w in zip(got[1:], want[1:]):
            assert g.dtype == w.dtype
            np.testing.assert_array_equal(g, w)


def test_the_jaw_fields_lattice_maps_sample_as_the_float_maps_do():
    import cv2

    rng = np.random.default_rng(3)
    for _ in range(20):
        bw, bh, step = int(rng.integers(20, 300)), int(rng.integers(20, 300)), int(rng.integers(1, 17))
        coarse = rng.normal(0, 5, ((bh - 1) // step + 2, (bw - 1) // step + 2, 2)).astype(np.float32)
        qx = np.ascontiguousarray(np.broadcast_to(np.arange(bw, dtype=np.float32) / step, (bh, bw)))
        qy = np.ascontiguousarray(np.broadcast_to((np.arange(bh, dtype=np.float32) / step)[:, None], (bh, bw)))
        want = cv2.remap(coarse, qx, qy, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        m1, m2 = jaw._lattice_maps(bw, bh, step)
        np.testing.assert_array_equal(cv2.remap(coarse, m1, m2, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE),
                                      want)


def test_compiled_detail_blend_is_the_numpy_one(monkeypatch):
    from vdub_studio.render import detail
    from vdub_studio.render.detail import blend_details, detail_taps

    rng = np.random.default_rng(9)
    _, weights = detail_taps(5)
    for _ in range(10):
        boxes = [None if rng.random() < 0.3 else rng.uniform(0.2, 5.0, (23, 31, 3)).astype(np.float32)
                 for _ in weights]
        boxes[2] = rng.uniform(0.2, 5.0, (23, 31, 3)).astype(np.float32)
        monkeypatch.setattr(detail, "USE_JIT", False)
        want = blend_details(boxes, weights, size=64, box=(5, 7, 36, 30))
        monkeypatch.setattr(detail, "USE_JIT", True)
        got = blend_details(boxes, weights, size=64, box=(5, 7, 36, 30))
        assert got.dtype == want.dtype == np.float32
        np.testing.assert_array_equal(got, want)
