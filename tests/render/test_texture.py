"""Unwrap into texture space and render back."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from render_synth import grid_mesh, smooth_image
from vdub_studio.render.raster import rasterise
from vdub_studio.render.texture import TextureSpace, facing_triangles, render_texture, unwrap


@pytest.fixture
def mesh():
    return grid_mesh()


def project(uv, w, h):
    """A non-affine placement of the grid in a w x h frame (bulge + shear), depth a dome."""
    x = 20 + uv[:, 0] * (w - 40) + 6 * np.sin(3 * uv[:, 1])
    y = 15 + uv[:, 1] * (h - 30) + 5 * np.sin(4 * uv[:, 0])
    z = -30 * (1 - (uv[:, 0] - 0.5) ** 2 - (uv[:, 1] - 0.5) ** 2)
    return np.column_stack([x, y, z]).astype(np.float32)


def psnr(a, b):
    mse = np.mean((np.asarray(a, np.float64) - np.asarray(b, np.float64)) ** 2)
    return 10 * np.log10(1.0 / mse)


def test_build_covers_the_layout(mesh):
    uv, tris = mesh
    ts = TextureSpace.build(uv, tris, size=64)
    rows, cols = np.nonzero(ts.mask)
    # texel centres inside [0.05, 0.95]^2 are covered, the rest is not
    centre = (np.arange(64) + 0.5) / 64
    inside = (centre >= 0.05) & (centre <= 0.95)
    np.testing.assert_array_equal(ts.mask, inside[:, None] & inside[None, :])
    # sampling the UVs themselves returns the texel centres
    s = ts.sample(uv)
    np.testing.assert_allclose(s[rows, cols, 0], centre[cols], atol=1e-5)
    np.testing.assert_allclose(s[rows, cols, 1], centre[rows], atol=1e-5)
    assert not ts.barycentric.flags.writeable


def test_unwrap_samples_the_frame_at_the_texel_positions(mesh):
    uv, tris = mesh
    h, w = 120, 160
    frame = smooth_image(h, w)
    v = project(uv, w, h)
    ts = TextureSpace.build(uv, tris, size=128)
    tex, valid = unwrap(frame, v, ts)
    assert valid.sum() == ts.mask.sum()
    pos = ts.sample(v)  # each texel's position in the frame
    rows, cols = np.nonzero(valid)
    px = np.rint(pos[rows, cols, 0]).astype(int)
    py = np.rint(pos[rows, cols, 1]).astype(int)
    near = (np.abs(pos[rows, cols, 0] - px) < 0.05) & (np.abs(pos[rows, cols, 1] - py) < 0.05)
    assert near.sum() > 20
    np.testing.assert_allclose(tex[rows[near], cols[near]], frame[py[near], px[near]] / 255.0, atol=3 / 255)
    assert np.all(tex[~valid] == 0)


def test_round_trip_reproduces_the_frame_inside_the_mesh(mesh):
    uv, tris = mesh
    h, w = 120, 160
    frame = smooth_image(h, w, seed=3)
    v = project(uv, w, h)
    ts = TextureSpace.build(uv, tris, size=256)
    tex, valid = unwrap(frame, v, ts)
    r = rasterise(v, tris, width=w, height=h, attributes=ts.texel_coords)
    back = render_texture(tex, r)
    inner = cv2.erode(r.mask.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
    assert inner.sum() > 0.8 * r.mask.sum()
    assert psnr(back[inner], frame[inner] / 255.0) > 40
    assert np.all(back[~r.mask] == 0)


def test_hidden_and_back_facing_texels_are_invalid():
    # two stacked quads: the second one (nearer) hides part of the first,
    # and is mirrored so that its winding is opposite (back-facing)
    uv = np.array([[0.0, 0.0], [0.5, 0.0], [0.0, 1.0], [0.5, 1.0],
                   [0.5, 0.0], [1.0, 0.0], [0.5, 1.0], [1.0, 1.0]], np.float32)
    tris = np.array([[0, 1, 2], [1, 3, 2], [4, 5, 6], [5, 7, 6]])
    far = np.array([[10, 10, 5], [50, 10, 5], [10, 50, 5], [50, 50, 5]], np.float32)
    near = np.array([[60, 10, 0], [30, 10, 0], [60, 50, 0], [30, 50, 0]], np.float32)
    v = np.concatenate([far, near])
    frame = smooth_image(64, 64)
    ts = TextureSpace.build(uv, tris, size=32)
    # the far quad has the larger projected area, so its winding is the front
    assert facing_triangles(v, tris).tolist() == [True, True, False, False]
    r = rasterise(v, tris, width=64, height=64)
    _, valid_plain = unwrap(frame, v, ts)
    _, valid_vis = unwrap(frame, v, ts, raster=r)
    assert valid_plain[:, :16].any() and not valid_plain[:, 16:].any()
    left = ts.mask[:, :16]
    pos = ts.sample(v)[:, :16, 0]
    hidden = left & (pos > 31)  # behind the near quad (x in [30, 60])
    assert hidden.sum() > 50
    assert not valid_vis[:, :16][hidden].any()
    assert valid_vis[:, :16][left & (pos < 29)].all()


def test_unwrap_rejects_mismatched_vertices(mesh):
    uv, tris = mesh
    ts = TextureSpace.build(uv, tris, size=16)
    with pytest.raises(ValueError, match="vertices_px"):
        unwrap(np.zeros((10, 10, 3), np.uint8), np.zeros((5, 3)), ts)


@pytest.mark.parametrize("box", [(5, 9, 40, 33), (0, 0, 64, 64), (63, 0, 64, 1)])
def test_unwrap_and_sample_of_a_box_are_that_box_of_the_whole(mesh, box):
    uv, tris = mesh
    ts = TextureSpace.build(uv, tris, size=64)
    h, w = 120, 160
    v = project(uv, w, h)
    frame = smooth_image(h, w, seed=3)
    raster = rasterise(v, tris, width=w, height=h)
    x0, y0, x1, y1 = box
    tex, valid = unwrap(frame, v, ts, raster=raster)
    btex, bvalid = unwrap(frame, v, ts, raster=raster, box=box)
    assert np.array_equal(btex, tex[y0:y1, x0:x1]) and np.array_equal(bvalid, valid[y0:y1, x0:x1])
    per_vertex = np.column_stack([v[:, 0], v[:, 1] * 2.0, np.arange(len(v), dtype=np.float32)])
    assert np.array_equal(ts.sample(per_vertex, box=box), ts.sample(per_vertex)[y0:y1, x0:x1])
    assert np.array_equal(ts.sample(per_vertex[:, 0], box=box, fill=-1.0),
                          ts.sample(per_vertex[:, 0], fill=-1.0)[y0:y1, x0:x1])
    with pytest.raises(ValueError, match="box"):
        ts.sample(per_vertex, box=(0, 0, 65, 10))
