"""Rasteriser against a brute-force per-pixel reference."""

from __future__ import annotations

import numpy as np
import pytest

from vdub_studio.render.raster import interpolate, rasterise


def brute_force(v, t, w, h):
    tri = np.full((h, w), -1)
    bary = np.zeros((h, w, 3))
    depth = np.full((h, w), np.inf)
    for r in range(h):
        for c in range(w):
            for i, (a, b, d) in enumerate(t):
                pa, pb, pd = v[a], v[b], v[d]
                m = np.array([[pa[0] - pd[0], pb[0] - pd[0]], [pa[1] - pd[1], pb[1] - pd[1]]])
                if abs(np.linalg.det(m)) < 1e-9:
                    continue
                l0, l1 = np.linalg.solve(m, [c - pd[0], r - pd[1]])
                l2 = 1 - l0 - l1
                if min(l0, l1, l2) < 0:
                    continue
                z = l0 * pa[2] + l1 * pb[2] + l2 * pd[2]
                if z < depth[r, c]:
                    depth[r, c], tri[r, c], bary[r, c] = z, i, (l0, l1, l2)
    return tri, bary, depth


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_matches_brute_force_on_overlapping_random_triangles(seed):
    rng = np.random.default_rng(seed)
    w, h = 37, 29
    v = np.column_stack([rng.uniform(-5, w + 5, 30), rng.uniform(-5, h + 5, 30), rng.uniform(0, 10, 30)])
    t = rng.integers(0, 30, size=(12, 3))
    r = rasterise(v, t, width=w, height=h, attributes=v[:, 2:3])
    tri, bary, depth = brute_force(v, t, w, h)
    assert (tri >= 0).sum() > 200  # the scene is not trivially empty
    np.testing.assert_array_equal(r.triangle, tri)
    np.testing.assert_array_equal(r.mask, tri >= 0)
    np.testing.assert_allclose(r.barycentric, bary, atol=1e-5)
    np.testing.assert_allclose(r.depth[tri >= 0], depth[tri >= 0], rtol=1e-5, atol=1e-4)
    assert np.all(np.isinf(r.depth[tri < 0]))
    # depth interpolated as an attribute equals the depth buffer
    np.testing.assert_allclose(r.attributes[..., 0][r.mask], r.depth[r.mask], atol=1e-4)


def test_nearer_triangle_wins_either_order():
    near = [[2, 2, 1.0], [20, 2, 1.0], [2, 20, 1.0]]
    far = [[0, 0, 5.0], [25, 0, 5.0], [0, 25, 5.0]]
    v = np.array(near + far)
    for t in ([[0, 1, 2], [3, 4, 5]], [[3, 4, 5], [0, 1, 2]]):
        t = np.array(t)
        r = rasterise(v, t, width=30, height=30)
        near_id = int(np.nonzero(t[:, 0] == 0)[0][0])
        assert r.triangle[5, 5] == near_id
        assert r.depth[5, 5] == pytest.approx(1.0)
        assert r.triangle[1, 1] == 1 - near_id  # only the far one covers (1, 1)


def test_shared_edges_leave_no_holes_in_a_grid_mesh():
    n = 12
    gx, gy = np.meshgrid(np.linspace(3.3, 40.7, n), np.linspace(2.1, 30.9, n))
    v = np.column_stack([gx.ravel(), gy.ravel(), np.zeros(n * n)])
    t = []
    for i in range(n - 1):
        for j in range(n - 1):
            a = i * n + j
            t += [[a, a + 1, a + n], [a + 1, a + n + 1, a + n]]
    r = rasterise(v, np.array(t), width=45, height=35, attributes=v[:, :2])
    inner = np.zeros((35, 45), bool)
    inner[3:31, 4:41] = True
    assert r.mask[inner].all()
    assert r.mask.sum() == inner.sum()
    assert r.bbox == (4, 3, 41, 31)
    # interpolated pixel positions reproduce the pixel centres
    rows, cols = np.nonzero(r.mask)
    np.testing.assert_allclose(r.attributes[rows, cols, 0], cols, atol=1e-3)
    np.testing.assert_allclose(r.attributes[rows, cols, 1], rows, atol=1e-3)
    np.testing.assert_allclose(interpolate(r, v[:, :2], np.array(t)), r.attributes, atol=1e-6)


def test_empty_and_offscreen_meshes():
    v = np.array([[-50.0, -50, 0], [-40, -50, 0], [-50, -40, 0]])
    r = rasterise(v, np.array([[0, 1, 2]]), width=8, height=6)
    assert not r.mask.any() and r.bbox == (0, 0, 0, 0)
    r = rasterise(v, np.zeros((0, 3), int), width=8, height=6)
    assert r.triangle.shape == (6, 8) and not r.mask.any()


def test_rejects_bad_input():
    v = np.zeros((3, 3))
    with pytest.raises(ValueError, match="triangles index"):
        rasterise(v, np.array([[0, 1, 3]]), width=4, height=4)
    with pytest.raises(ValueError, match="shape"):
        rasterise(np.zeros((3, 4)), np.array([[0, 1, 2]]), width=4, height=4)
    with pytest.raises(ValueError, match="positive"):
        rasterise(v, np.array([[0, 1, 2]]), width=0, height=4)


@pytest.mark.skipif(not __import__("vdub_studio.render._raster_jit", fromlist=["x"]).HAVE_NUMBA,
                    reason="numba is not installed: only the NumPy scan runs")
@pytest.mark.parametrize("grid", [None, 0.5])
def test_compiled_scan_is_bit_identical_to_the_numpy_scan(monkeypatch, grid):
    import vdub_studio.render.raster as raster

    rng = np.random.default_rng(7 if grid is None else 8)
    for _ in range(60):
        n = int(rng.integers(3, 60))
        v = np.column_stack([rng.uniform(-5, 45, n), rng.uniform(-5, 35, n), rng.normal(size=n)])
        if grid is not None:  # vertices on half pixels: centres on edges, z ties
            v[:, :2] = np.round(v[:, :2] / grid) * grid
            v[:, 2] = np.round(v[:, 2])
        t = rng.integers(0, n, (int(rng.integers(1, 80)), 3))
        attr = rng.normal(size=(n, 4))
        monkeypatch.setattr(raster, "USE_JIT", False)
        want = rasterise(v, t, width=40, height=30, attributes=attr)
        want_i = interpolate(want, attr[:, :2], t)
        monkeypatch.setattr(raster, "USE_JIT", True)
        got = rasterise(v, t, width=40, height=30, attributes=attr)
        assert got.bbox == want.bbox
        for name in ("triangle", "barycentric", "depth", "mask", "attributes"):
            assert np.array_equal(getattr(got, name), getattr(want, name)), name
        assert np.array_equal(interpolate(got, attr[:, :2], t), want_i)
