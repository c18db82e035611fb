"""Normals, subdivision, SH basis and the albedo/lighting ALS."""

from __future__ import annotations

import numpy as np
import pytest
from render_synth import grid_mesh

from vdub_studio.render.lighting import (
    estimate_albedo_lighting,
    normalize,
    sh_basis,
    shade,
    subdivide,
    vertex_normals,
)


def fibonacci_sphere(n):
    i = np.arange(n) + 0.5
    phi = np.arccos(1 - 2 * i / n)
    theta = np.pi * (1 + 5 ** 0.5) * i
    return np.column_stack([np.cos(theta) * np.sin(phi), np.sin(theta) * np.sin(phi), np.cos(phi)])


def uv_sphere(n_lat=16, n_lon=24):
    lat = np.linspace(0.15, np.pi - 0.15, n_lat)
    lon = np.linspace(0, 2 * np.pi, n_lon, endpoint=False)
    la, lo = np.meshgrid(lat, lon, indexing="ij")
    v = np.column_stack([np.sin(la.ravel()) * np.cos(lo.ravel()), np.sin(la.ravel()) * np.sin(lo.ravel()),
                         np.cos(la.ravel())])
    t = []
    for i in range(n_lat - 1):
        for j in range(n_lon):
            a, b = i * n_lon + j, i * n_lon + (j + 1) % n_lon
            t += [[a, a + n_lon, b], [b, a + n_lon, b + n_lon]]
    return v, np.array(t)


def test_sh_basis_is_orthonormal_on_the_sphere():
    n = fibonacci_sphere(40000)
    Y = sh_basis(n).astype(np.float64)
    gram = Y.T @ Y * (4 * np.pi / len(n))
    np.testing.assert_allclose(gram, np.eye(9), atol=2e-3)


def test_vertex_normals_of_a_sphere_are_radial_and_outward():
    v, t = uv_sphere()
    n = vertex_normals(v, t)
    dots = np.sum(n * v, axis=1)
    assert np.all(dots > 0.98)
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-5)
    # reversing the winding flips them
    np.testing.assert_allclose(vertex_normals(v, t[:, ::-1]), -n, atol=1e-6)


def test_midpoint_subdivision():
    uv, t = grid_mesh(5)
    v3 = np.column_stack([uv, np.zeros(len(uv))])
    s = subdivide(t, len(uv))
    n_edges = 3 * 4 * 4 + 2 * 4  # grid 5x5: 16 quads -> edges = 40 + 16 diagonals
    assert len(s.edges) == 56 == n_edges + 0
    assert s.triangles.shape == (4 * len(t), 3)
    vs = s.apply(v3)
    assert vs.shape == (len(uv) + 56, 3)

    def areas(v, tri):
        return np.cross(v[tri[:, 1]] - v[tri[:, 0]], v[tri[:, 2]] - v[tri[:, 0]])[:, 2]

    a0, a1 = areas(v3, t), areas(vs, s.triangles)
    assert np.all(np.sign(a1) == np.sign(a0[0]))  # winding kept
    assert a1.sum() == pytest.approx(a0.sum())
    # every edge is used by the new mesh and each midpoint is the mean of its ends
    np.testing.assert_allclose(vs[len(uv):], 0.5 * (v3[s.edges[:, 0]] + v3[s.edges[:, 1]]))


def random_rotation(rng, max_angle):
    axis = normalize(rng.normal(size=3))
    ang = rng.uniform(-max_angle, max_angle)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(ang) * k + (1 - np.cos(ang)) * k @ k


TRUE_SH = np.array([
    [3.0, 2.8, 2.6],  # DC
    [-0.4, -0.35, -0.3],  # y (light from above: y is down)
    [-1.2, -1.1, -1.0],  # z (light from the camera side: z away from camera)
    [0.5, 0.45, 0.4],  # x
    [0.1, 0.1, 0.08], [0.05, 0.04, 0.03], [-0.2, -0.2, -0.15], [0.06, 0.05, 0.05], [0.1, 0.1, 0.1],
])


def synthetic_shot(n_frames=25, size=12, seed=0, sh_of_frame=None):
    rng = np.random.default_rng(seed)
    albedo = rng.uniform(0.15, 0.9, size=(size, size, 3))
    base = normalize(np.column_stack([rng.uniform(-0.7, 0.7, (size * size, 2)), -np.ones(size * size)]))
    frames = []
    for t in range(n_frames):
        R = random_rotation(rng, 0.6)
        nrm = (base @ R.T).reshape(size, size, 3)
        sh = TRUE_SH if sh_of_frame is None else sh_of_frame(t)
        tex = albedo * (sh_basis(nrm) @ sh)
        valid = (tex > 0).all(axis=2) & (rng.random((size, size)) > 0.1)
        frames.append((np.where(valid[..., None], tex, 0).astype(np.float32), valid, nrm.astype(np.float32)))
    return albedo, frames


def test_global_als_recovers_albedo_and_lighting_up_to_scale():
    albedo, frames = synthetic_shot()
    res = estimate_albedo_lighting(iter(frames), iterations=500)  # a one-shot stream is enough
    seen = res.observed > 0
    assert seen.all()
    ratio = res.albedo / albedo
    for c in range(3):
        r = ratio[..., c][seen]
        assert r.std() / r.mean() < 1e-3
        # lighting is the truth divided by the same scale
        np.testing.assert_allclose(res.sh[:, c] * r.mean(), TRUE_SH[:, c], rtol=1e-3, atol=1e-3)
    assert res.rms < 1e-4
    # the DC shading term is normalised to 1
    np.testing.assert_allclose(res.sh[0] * 0.28209479, 1.0, rtol=1e-5)
    # shading the estimate reproduces the observed textures
    tex, valid, nrm = frames[3]
    np.testing.assert_allclose(shade(res.albedo, nrm, res.sh)[valid], tex[valid], atol=1e-3)


def test_per_frame_lighting_tracks_a_changing_light():
    def sh_of_frame(t):
        sh = TRUE_SH.copy()
        sh[3] = 0.8 * np.sin(t / 3.0)  # the light swings left and right
        return sh

    albedo, frames = synthetic_shot(n_frames=12, seed=1, sh_of_frame=sh_of_frame)
    res_global = estimate_albedo_lighting(frames)
    res = estimate_albedo_lighting(frames, lighting="per_frame", passes=8)
    assert res.sh.shape == (12, 9, 3)
    assert res.rms < 0.05 * res_global.rms  # the per-frame model explains the swing
    k = (res.albedo / albedo)[..., 0].mean()
    est_x = res.sh[:, 3, 0] * k
    true_x = np.array([sh_of_frame(t)[3, 0] for t in range(12)])
    # ALS converges slowly along a near-ambiguity (albedo vs. lighting), hence a loose bound
    assert np.corrcoef(est_x, true_x)[0, 1] > 0.8
    with pytest.raises(ValueError, match="callable"):
        estimate_albedo_lighting(iter(frames), lighting="per_frame")


def test_estimate_rejects_empty_and_malformed_streams():
    with pytest.raises(ValueError, match="empty"):
        estimate_albedo_lighting([])
    with pytest.raises(ValueError, match="observation"):
        estimate_albedo_lighting([(np.zeros((4, 4, 3)), np.ones((4, 4), bool), np.zeros((4, 3)))])
