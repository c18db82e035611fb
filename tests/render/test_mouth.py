"""The render-mouth stage on a synthetic face-like mesh."""

from __future__ import annotations

import numpy as np
import pytest
from render_synth import grid_mesh, smooth_image

from vdub_studio.render.lighting import estimate_albedo_lighting, normalize
from vdub_studio.render.mouth import detail_ratio, project, render_mouth
from vdub_studio.render.raster import rasterise
from vdub_studio.render.texture import TextureSpace, unwrap

N = 22  # 484 vertices: every index of JAW_CONTOUR exists


@pytest.fixture(scope="module")
def scene():
    uv, tris = grid_mesh(N)
    canon = np.column_stack([(uv[:, 0] - 0.5) * 14, (0.5 - uv[:, 1]) * 16,
                             4 * (1 - 2 * (uv[:, 0] - 0.5) ** 2 - 2 * (uv[:, 1] - 0.5) ** 2)])
    rot = np.diag([1.0, -1.0, -1.0])  # canonical (y up, z to viewer) -> pixels (y down, z away)
    v_px = project(canon, rot, 6.0, np.array([80.0, 70.0, 0.0]))
    h, w = 140, 160
    frame = smooth_image(h, w, seed=5)
    ts = TextureSpace.build(uv, tris, size=128)
    normals = np.tile([0.0, 0.0, -1.0], (len(uv), 1)).astype(np.float32)
    raster = rasterise(v_px, tris, width=w, height=h)
    tex, valid = unwrap(frame, v_px, ts, raster=raster)
    nrm_uv = normalize(ts.sample(normals))
    res = estimate_albedo_lighting([(tex, valid, nrm_uv)])
    weight = ((uv[:, 1] > 0.45) & (np.abs(uv[:, 0] - 0.5) < 0.35)).astype(np.float32)
    return dict(uv=uv, tris=tris, canon=canon, rot=rot, v_px=v_px, frame=frame, ts=ts, normals=normals,
                tex=tex, valid=valid, nrm_uv=nrm_uv, res=res, weight=weight)


def run(scene, synth=None, **kw):
    return render_mouth(
        scene["frame"], original_vertices_px=scene["v_px"],
        synth_vertices_px=scene["v_px"] if synth is None else synth,
        synth_normals=scene["normals"], texture_space=scene["ts"], albedo=scene["res"].albedo,
        sh=scene["res"].sh, mouth_weight=scene["weight"], interior="none", **kw)


def test_own_geometry_with_own_detail_reproduces_the_frame(scene):
    detail = detail_ratio(scene["tex"], scene["valid"], scene["res"].albedo, scene["nrm_uv"], scene["res"].sh)
    out = run(scene, detail=detail, feather_px=3)
    f = scene["frame"]
    inside = out.alpha > 0
    assert inside.sum() > 1000
    err = out.frame[inside].astype(float) - f[inside]
    psnr = 10 * np.log10(255.0 ** 2 / np.mean(err ** 2))
    assert psnr > 35
    np.testing.assert_array_equal(out.frame[~out.change_region], f[~out.change_region])
    assert not out.change_region[:40].any()  # the upper face is never touched


def test_zero_strength_returns_the_frame_unchanged(scene):
    synth = scene["v_px"].copy()
    synth[:, 1] += 4 * scene["weight"]
    out = run(scene, synth=synth, strength=0.0)
    np.testing.assert_array_equal(out.frame, scene["frame"])


def test_lowered_jaw_warps_the_chin_and_stays_inside_the_region(scene):
    synth = scene["v_px"].copy()
    drop = 5.0 * scene["weight"] * (scene["uv"][:, 1] - 0.45) / 0.55
    synth[:, 1] += drop
    out = run(scene, synth=synth)
    f = scene["frame"]
    np.testing.assert_array_equal(out.frame[~out.change_region], f[~out.change_region])
    changed = np.any(out.frame != f, axis=2)
    assert changed.sum() > 500
    assert not (changed & ~out.change_region).any()
    # the warp reaches below the mesh (the neck follows the chin)
    below = np.zeros_like(changed)
    below[int(scene["v_px"][:, 1].max()) + 2:] = True
    assert (out.change_region & below).any()


def test_render_mouth_rejects_bad_input(scene):
    with pytest.raises(ValueError, match="mouth_weight"):
        render_mouth(scene["frame"], original_vertices_px=scene["v_px"], synth_vertices_px=scene["v_px"],
                     synth_normals=scene["normals"], texture_space=scene["ts"], albedo=scene["res"].albedo,
                     sh=scene["res"].sh, mouth_weight=np.ones(3))
    with pytest.raises(ValueError, match="nothing to render"):
        render_mouth(
            scene["frame"], original_vertices_px=scene["v_px"], synth_vertices_px=scene["v_px"],
            synth_normals=scene["normals"], texture_space=scene["ts"], albedo=scene["res"].albedo,
            sh=scene["res"].sh, mouth_weight=np.full(len(scene["uv"]), 0.2, np.float32))


def test_per_frame_lighting_is_spread_over_the_shot_frames(scene):
    from vdub_studio.core.performance import ARKIT_NAMES, FaceTrack
    from vdub_studio.render.shot import estimate_appearance

    f = 5
    nv = len(scene["uv"])
    lm = np.zeros((f, nv, 3), np.float32)
    lm[:] = scene["v_px"]
    valid = np.array([True, False, True, True, False])
    track = FaceTrack(fps=25.0, width=160, height=140, landmarks=lm, raw_landmarks=lm,
                      blendshapes=np.zeros((f, len(ARKIT_NAMES))), transforms=np.tile(np.eye(4), (f, 1, 1)),
                      valid=valid, interpolated=np.zeros(f, bool), confidence=valid.astype(float),
                      canonical=np.tile(scene["canon"], (f, 1, 1)), rotation=np.tile(scene["rot"], (f, 1, 1)),
                      scale=np.full(f, 6.0), translation=np.tile([80.0, 70.0, 0.0], (f, 1)),
                      face_count=valid.astype(np.int16))
    frames = [(t, np.clip(scene["frame"].astype(int) + 20 * t, 0, 255).astype(np.uint8)) for t in range(f)]
    app = estimate_appearance(lambda: iter(frames), track, uv=scene["uv"], triangles=scene["tris"],
                              rest_vertices=scene["canon"], size=64, lighting="per_frame")
    assert app.sh.shape == (f, 9, 3)
    # invalid frames take the lighting of the nearest usable frame
    assert np.array_equal(app.sh[1], app.sh[0]) and np.array_equal(app.sh[4], app.sh[3])
    # frames brighten over time, and so does the estimated shading
    from vdub_studio.render.mouth import camera_normals
    from vdub_studio.render.lighting import sh_basis

    ts = app.texture_space
    nrm = normalize(ts.sample(camera_normals(scene["canon"], scene["tris"], scene["rot"])))[ts.mask]
    mean_shading = [float((sh_basis(nrm) @ app.sh[t])[:, 0].mean()) for t in (0, 2, 3)]
    assert mean_shading[0] < mean_shading[1] < mean_shading[2]


def test_interior_callable_draws_into_the_warped_crop_and_extends_the_region(scene):
    seen = {}

    def fill(background, origin):
        seen["origin"], seen["shape"] = origin, background.shape
        out = background.copy()
        mask = np.zeros(background.shape[:2], bool)
        mask[-3:, :4] = True  # a corner of the crop, outside the face
        out[mask] = 7
        return out, mask

    out = render_mouth(scene["frame"], original_vertices_px=scene["v_px"], synth_vertices_px=scene["v_px"],
                       synth_normals=scene["normals"], texture_space=scene["ts"], albedo=scene["res"].albedo,
                       sh=scene["res"].sh, mouth_weight=scene["weight"], interior=fill)
    x0, y0, x1, y1 = out.roi
    assert seen["origin"] == (x0, y0) and seen["shape"][:2] == (y1 - y0, x1 - x0)
    corner = np.s_[y1 - 3:y1, x0:x0 + 4]
    assert np.all(out.frame[corner] == 7) and out.change_region[corner].all()
    f = scene["frame"]
    np.testing.assert_array_equal(out.frame[~out.change_region], f[~out.change_region])


def test_the_render_reads_detail_only_inside_the_texel_box(scene):
    # what lies outside texel_box of the drawn triangles never reaches the frame
    from vdub_studio.render.mouth import mouth_triangles, texel_box

    ts = scene["ts"]
    detail = detail_ratio(scene["tex"], scene["valid"], scene["res"].albedo, scene["nrm_uv"], scene["res"].sh)
    x0, y0, x1, y1 = texel_box(ts.texel_coords, mouth_triangles(ts.triangles, scene["weight"]), ts.size)
    assert 0 < (x1 - x0) * (y1 - y0) < ts.size ** 2
    other = np.full_like(detail, 3.0)
    other[y0:y1, x0:x1] = detail[y0:y1, x0:x1]
    synth = scene["v_px"].copy()
    synth[:, 1] += 2.5 * scene["weight"]
    a = run(scene, synth=synth, detail=detail, feather_px=3)
    b = run(scene, synth=synth, detail=other, feather_px=3)
    assert np.array_equal(a.frame, b.frame)
    # and inside the box it does
    other[y0:y1, x0:x1] *= 1.5
    assert not np.array_equal(run(scene, synth=synth, detail=other, feather_px=3).frame, a.frame)
    with pytest.raises(ValueError, match="detail"):
        run(scene, detail=detail[:10])


def _deep_run(scene, frame, synth, interior="none"):
    from vdub_studio.render.mouth import render_mouth_patch

    return render_mouth_patch(
        lambda b: frame[b[1]:b[3], b[0]:b[2]], frame.shape[:2], original_vertices_px=scene["v_px"],
        synth_vertices_px=synth, synth_normals=scene["normals"], texture_space=scene["ts"],
        albedo=scene["res"].albedo, sh=scene["res"].sh, mouth_weight=scene["weight"], feather_px=3,
        interior=interior)


def _ten_bit_gradient(h: int, w: int) -> np.ndarray:
    """A smooth 10-bit RGB ramp (1023 levels across the frame's diagonal) at full 16-bit scale."""
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float64)
    ramp = (xx / (w - 1) + yy / (h - 1)) / 2.0
    rgb = np.stack([200 + 600 * ramp, 300 + 400 * ramp, 700 - 500 * ramp], axis=2)
    return (np.rint(rgb) * 65535.0 / 1023.0).round().astype(np.uint16)


def test_a_ten_bit_box_is_rendered_at_its_depth_not_through_eight_bits(scene):
    h, w = scene["frame"].shape[:2]
    f16 = _ten_bit_gradient(h, w)
    synth = scene["v_px"].copy()
    synth[:, 1] += 4.0 * scene["weight"] * (scene["uv"][:, 1] - 0.45) / 0.55  # the jaw drops: warp + blend

    def fill(background, origin):  # an interior drawn in 8 bits (as the product's callable does)
        out = background.copy()
        mask = np.zeros(background.shape[:2], bool)
        mask[-3:, :4] = True
        out[mask] = out[mask] // 2
        return out, mask

    deep = _deep_run(scene, f16, synth, interior=fill)
    ref = _deep_run(scene, f16.astype(np.float32) / 65535.0, synth, interior=fill)  # the float reference
    assert deep.patch.dtype == np.uint16 and ref.patch.dtype == np.float32
    x0, y0, x1, y1 = deep.roi
    crop = f16[y0:y1, x0:x1]
    region = deep.roi_region
    # untouched pixels are the source's samples, bit for bit
    np.testing.assert_array_equal(deep.patch[~region], crop[~region])
    # the changed pixels match the float render within a fraction of a 10-bit step (8 bits would be 2 steps off)
    err = np.abs(deep.patch.astype(np.float64) / 65535.0 - ref.patch.astype(np.float64)) * 1023.0
    assert err[region].max() <= 0.5
    ten = np.rint(deep.patch.astype(np.float64) * 1023.0 / 65535.0).astype(int)
    blended = deep.roi_alpha > 0.999
    assert blended.sum() > 500
    assert len(np.unique(ten[blended])) > 256  # 8 bits would give at most 256
    # an 8-bit render of the same frame lands on multiples of 257 where the face was blended in; the deep one does not
    eight = _deep_run(scene, (f16 // 257).astype(np.uint8), synth, interior=fill)
    assert np.abs(eight.patch.astype(np.float64) / 255.0 - ref.patch)[region].max() > 0.5 / 1023.0
    assert np.count_nonzero(deep.patch[blended] % 257) > 0.5 * deep.patch[blended].size
    # the interior's 8-bit change lands on the deep background, its low bits kept
    from vdub_studio.render.composite import to_u8

    corner = np.s_[-3:, :4]
    u8 = to_u8(crop[corner]).astype(np.int64)
    expect = crop[corner].astype(np.int64) + 257 * (u8 // 2 - u8)
    np.testing.assert_array_equal(deep.patch[corner], expect)
