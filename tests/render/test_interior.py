"""Mouth interior: polygon warps, teeth proxies, cavity, the retrieved-frame mode (docs/method.md section 6)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from vdub_studio.capture import canonical_mesh
from vdub_studio.core.performance import FaceTrack
from vdub_studio.render.interior import (
    DEFAULT_MODE,
    INTERIOR_MODES,
    best_teeth_frame,
    build_teeth_model,
    draw_cavity,
    draw_proxies,
    inner_lip_polygon,
    opening_gain,
    render_interior,
    teeth_score,
)
from vdub_studio.render.interior_warp import polygon_area, polygon_mask, warp_polygon, warp_quad
from vdub_studio.core.face_geometry import INNER_LIPS
from vdub_studio.render.mouth import project
from vdub_studio.core.face_geometry import inner_lip_gap

H, W = 200, 240
SCALE = 12.0  # px per cm
#: canonical (y up, z towards the camera) -> pixels (y down, z away)
FLIP = np.diag([1.0, -1.0, -1.0])


def rot_z(deg: float) -> np.ndarray:
    a = np.radians(deg)
    return np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1.0]])


def pose(dx: float = 0.0, dy: float = 0.0, deg: float = 0.0):
    return rot_z(deg) @ FLIP, SCALE, np.array([W / 2 + dx, H / 2 - 30 + dy, 0.0])


def open_mouth(vertices: np.ndarray, cm: float) -> np.ndarray:
    """Drop everything below the lip line (lower lip, chin) by ``cm``."""
    v = np.array(vertices, dtype=np.float64)
    mid = 0.5 * (v[13, 1] + v[14, 1])
    below = (v[:, 1] < mid) & (v[:, 1] > -12) & (np.abs(v[:, 0]) < 6.5)
    v[below, 1] -= cm
    return v


def to_px(canonical: np.ndarray, p) -> np.ndarray:
    px = project(canonical, *p).astype(np.float64)
    return np.concatenate([px, np.repeat(px[:1], 10, axis=0)])  # 478 rows, like the tracker


def make_track(canonicals: list[np.ndarray], poses: list) -> FaceTrack:
    f = len(canonicals)
    lm = np.stack([to_px(c, p) for c, p in zip(canonicals, poses)])
    return FaceTrack(
        fps=25.0, width=W, height=H, landmarks=lm, raw_landmarks=lm, blendshapes=np.zeros((f, 52)),
        transforms=np.tile(np.eye(4), (f, 1, 1)), valid=np.ones(f, bool), interpolated=np.zeros(f, bool),
        confidence=np.ones(f), canonical=np.stack(canonicals), rotation=np.stack([p[0] for p in poses]),
        scale=np.array([p[1] for p in poses]), translation=np.stack([p[2] for p in poses]),
        face_count=np.ones(f, np.int16),
    )


@pytest.fixture(scope="module")
def rest():
    return canonical_mesh().vertices.astype(np.float64)


def skin_frame(value=(190, 140, 120)) -> np.ndarray:
    return np.tile(np.array(value, np.uint8), (H, W, 1))


def teeth_frame(landmarks: np.ndarray, *, interior=(40, 15, 15), marks=True) -> np.ndarray:
    """A skin-coloured frame whose inner-lip opening is dark, with a white upper and a green lower marker."""
    img = skin_frame()
    poly = inner_lip_polygon(landmarks)
    img[polygon_mask(poly, (H, W))] = interior
    if marks:
        up = landmarks[13, :2]
        lo = landmarks[14, :2]
        cx = int(round(up[0]))
        uy, ly = int(round(up[1])) + 2, int(round(lo[1])) - 3
        img[uy:uy + 2, cx - 3:cx + 3] = (255, 255, 255)
        img[ly:ly + 2, cx - 3:cx + 3] = (0, 255, 0)
    return img


def centroid(mask: np.ndarray) -> np.ndarray:
    ys, xs = np.nonzero(mask)
    assert len(xs), "marker not drawn"
    return np.array([xs.mean(), ys.mean()])


# --- polygon warps ---------------------------------------------------------------------------------------------

def coordinate_image(h, w):
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float32)
    return np.dstack([xs, ys])


def test_warp_polygon_maps_vertices_onto_the_target_and_fills_only_its_inside():
    src_poly = np.array([[20, 30], [50, 22], [80, 30], [84, 50], [50, 62], [18, 50]], float)
    dst_poly = np.array([[110, 60], [140, 40], [170, 58], [176, 90], [140, 104], [106, 86]], float)
    src = coordinate_image(100, 120)
    warped, mask = warp_polygon(src, src_poly, dst_poly, shape=(150, 200))
    # each target vertex takes the source vertex's coordinates (integer vertices: exact pixel centres)
    inside_vertices = [k for k in range(len(dst_poly)) if mask[int(dst_poly[k, 1]), int(dst_poly[k, 0])]]
    assert len(inside_vertices) >= 3
    for k in inside_vertices:
        x, y = dst_poly[k].astype(int)
        np.testing.assert_allclose(warped[y, x], src_poly[k], atol=1e-3)
    # the pixel nearest the target centroid maps next to the source centroid (fan centres correspond)
    c = np.round(dst_poly.mean(axis=0)).astype(int)
    assert np.linalg.norm(warped[c[1], c[0]] - src_poly.mean(axis=0)) < 1.5
    # the whole inside is written, nothing outside
    assert mask.sum() == pytest.approx(polygon_area(dst_poly), rel=0.05)
    assert np.array_equal(mask, polygon_mask(dst_poly, (150, 200)))
    assert not warped[~mask].any()
    # every warped value comes from inside the source polygon
    src_inside = polygon_mask(src_poly, (100, 120), dilate_px=1)
    pts = np.round(warped[mask]).astype(int)
    assert src_inside[pts[:, 1], pts[:, 0]].mean() > 0.99


@pytest.mark.parametrize("grid", [None, 1.0, 0.5])
def test_polygon_mask_is_the_fan_rasterisation_of_star_shaped_polygons(grid):
    # polygon_mask fills star-shaped loops by scanlines; it must cover exactly the pixel
    # centres the rasteriser gives the fan of triangles (which warp_polygon maps), edge-on
    # centres (integer and half-integer vertices) included
    from vdub_studio.render.interior_warp import _is_star, fan_triangles
    from vdub_studio.render.raster import rasterise

    rng = np.random.default_rng({None: 0, 1.0: 1, 0.5: 2}[grid])
    checked = 0
    while checked < 150:
        k = int(rng.integers(3, 24))
        ang = np.sort(rng.uniform(0, 2 * np.pi, k))
        rad = rng.uniform(2, 30) * rng.uniform(0.3, 1.0, k)
        c = rng.uniform(-10, 90, 2)
        poly = np.column_stack([c[0] + rad * np.cos(ang), c[1] + 0.4 * rad * np.sin(ang)])
        if grid is not None:
            poly = np.round(poly / grid) * grid
        if polygon_area(poly) < 1.0 or not _is_star(poly, poly.mean(axis=0)):
            continue
        fan = np.concatenate([poly, poly.mean(axis=0)[None]])
        want = rasterise(fan, fan_triangles(len(poly)), width=100, height=80).mask
        assert np.array_equal(polygon_mask(poly, (80, 100)), want)
        checked += 1


def test_warp_polygon_is_a_translation_for_a_translated_polygon():
    rng = np.random.default_rng(1)
    src = rng.integers(0, 255, (60, 80, 3), dtype=np.uint8)
    poly = np.array([[10, 20], [30, 12], [50, 20], [52, 35], [30, 44], [8, 35]], float)
    warped, mask = warp_polygon(src, poly, poly + [17, 9], shape=(80, 100))
    ys, xs = np.nonzero(mask)
    np.testing.assert_allclose(warped[ys, xs], src[ys - 9, xs - 17], atol=1e-3)


def test_dilated_warp_extends_the_edge_maps():
    src = coordinate_image(60, 80)
    poly = np.array([[10, 10], [40, 10], [40, 30], [10, 30]], float)
    warped, mask = warp_polygon(src, poly, poly + [5, 3], shape=(60, 80), dilate_px=2)
    assert mask[18, 13] and not polygon_mask(poly + [5, 3], (60, 80))[18, 13]
    np.testing.assert_allclose(warped[18, 13], [8, 15], atol=1e-3)


def test_zero_area_polygon_draws_nothing():
    line = np.column_stack([np.linspace(10, 50, 20), np.full(20, 30.0)])
    warped, mask = warp_polygon(skin_frame(), line, line, shape=(H, W))
    assert not mask.any() and not warped.any()
    frame = skin_frame()
    out = render_interior(frame, synth_inner_lip_px=line, opening=0.2, mode="retrieved",
                          retrieved_frame=skin_frame((10, 10, 10)), retrieved_inner_lip_px=line + [0, 1])
    assert not out.mask.any() and np.array_equal(out.frame, frame)


def test_warp_quad_draws_inside_the_quad_and_the_clip_only():
    tex = coordinate_image(40, 40)
    sq = np.array([[0, 0], [39, 0], [39, 39], [0, 39]], float)
    tq = sq * 0.5 + [20, 10]
    clip = np.zeros((60, 80), bool)
    clip[:, :35] = True
    drawn, mask = warp_quad(tex, sq, tq, clip=clip)
    assert mask.any() and not mask[:, 35:].any() and not drawn[~mask].any()
    np.testing.assert_allclose(drawn[20, 30], [20, 20], atol=1e-3)


# --- closed mouth and brightness ---------------------------------------------------------------------------------

def test_closed_mouth_draws_no_light(rest, teeth_setup):
    track, opened, teeth = teeth_setup
    p = pose()
    src_lm = to_px(open_mouth(rest, 0.8), p)
    src = teeth_frame(src_lm)
    open_poly = inner_lip_polygon(src_lm)
    frame = skin_frame()
    # lips closed on top of each other: nothing at all
    poly_closed = inner_lip_polygon(to_px(rest, p))
    poly_closed[11:] = poly_closed[9:0:-1]  # the lower lip lies on the upper one
    assert polygon_area(poly_closed) == 0.0
    for mode in INTERIOR_MODES:
        out = render_interior(frame, synth_inner_lip_px=poly_closed, opening=0.2, mode=mode, teeth=teeth,
                              synth_canonical=opened, rotation=p[0], scale=p[1], translation=p[2],
                              retrieved_frame=src, retrieved_inner_lip_px=open_poly)
        assert not out.mask.any()
        assert np.array_equal(out.frame, frame)
        # a closed opening (gap below CLOSED_RATIO) over a polygon with area: only the dark seam, no teeth
        seam = render_interior(frame, synth_inner_lip_px=open_poly, opening=0.0, mode=mode, teeth=teeth,
                               synth_canonical=opened, rotation=p[0], scale=p[1], translation=p[2],
                               retrieved_frame=src, retrieved_inner_lip_px=open_poly)
        lit = render_interior(frame, synth_inner_lip_px=open_poly, opening=teeth.opening, mode=mode, teeth=teeth,
                              synth_canonical=opened, rotation=p[0], scale=p[1], translation=p[2],
                              retrieved_frame=src, retrieved_inner_lip_px=open_poly)
        assert seam.mask.any() and np.array_equal(seam.frame[~seam.mask], frame[~seam.mask])
        assert (seam.frame[seam.mask].min(axis=1) > 200).sum() == 0
        assert (lit.frame[lit.mask].min(axis=1) > 200).sum() >= 4
        assert seam.frame[seam.mask].mean() < frame[seam.mask].mean() - 50
    assert opening_gain(0.0, reference=0.2) == 0.0


def test_brightness_grows_with_the_opening(rest):
    p = pose()
    src_lm = to_px(open_mouth(rest, 0.8), p)
    src = teeth_frame(src_lm, interior=(120, 100, 100), marks=False)
    poly = inner_lip_polygon(src_lm)
    means = []
    for opening in (0.03, 0.08, 0.15, 0.25):
        out = render_interior(skin_frame(), synth_inner_lip_px=poly, opening=opening, mode="retrieved",
                              retrieved_frame=src, retrieved_inner_lip_px=poly, retrieved_opening=0.25)
        means.append(out.frame[out.mask].astype(float).mean())
    assert np.all(np.diff(means) > 1.0)
    gains = [opening_gain(o, reference=0.2) for o in np.linspace(0.03, 0.4, 12)]
    assert np.all(np.diff(gains) >= 0) and gains[0] < gains[-1]


# --- teeth frame --------------------------------------------------------------------------------------------------

def test_teeth_frame_chooser_picks_the_bright_interior(rest):
    cans, poses = [], []
    for k in range(6):
        cans.append(open_mouth(rest, 0.0 if k == 0 else 0.8))
        poses.append(pose(dx=k))
    track = make_track(cans, poses)
    assert inner_lip_gap(track.canonical[1]) > 0.1
    frames = [teeth_frame(track.landmarks[t], interior=(35, 12, 12), marks=False) for t in range(6)]
    bright = 4
    frames[bright] = teeth_frame(track.landmarks[bright], interior=(235, 230, 220), marks=False)
    # the closed frame 0 with a white interior is not a candidate
    frames[0] = teeth_frame(track.landmarks[0], interior=(255, 255, 255), marks=False)
    assert teeth_score(frames[bright], track.landmarks[bright]) > teeth_score(frames[1], track.landmarks[1])
    assert best_teeth_frame(track, list(enumerate(frames))) == bright

    class Reader:
        def frame(self, t):
            return frames[t]

    assert best_teeth_frame(track, Reader()) == bright


# --- billboards ---------------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def teeth_setup(rest):
    opened = open_mouth(rest, 0.8)
    track = make_track([opened], [pose()])
    img = teeth_frame(track.landmarks[0])
    return track, opened, build_teeth_model(track, img, 0)


def draw(teeth, canonical, p):
    poly = inner_lip_polygon(project(canonical, *p))
    rgb, mask = draw_proxies((H, W), teeth, polygon=poly, synth_canonical=canonical, rotation=p[0],
                             scale=p[1], translation=p[2], dilate_px=0)
    white = mask & (rgb.min(axis=2) > 0.9)
    green = mask & (rgb[..., 1] > 0.9) & (rgb[..., 0] < 0.3)
    return rgb, mask, white, green


def test_billboards_reproduce_the_teeth_frame_in_its_own_pose(teeth_setup):
    track, opened, teeth = teeth_setup
    rgb, mask, white, green = draw(teeth, opened, pose())
    img = teeth_frame(track.landmarks[0])
    inside = polygon_mask(inner_lip_polygon(track.landmarks[0]), (H, W))
    core = cv2.erode(inside.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
    assert core.sum() > 50
    err = np.abs(rgb[core] * 255 - img[core]).mean()
    assert err < 12
    assert white.sum() >= 6 and green.sum() >= 6


def test_billboards_follow_the_pose(teeth_setup):
    track, opened, teeth = teeth_setup
    _, _, w0, g0 = draw(teeth, opened, pose())
    # a translation moves both by the same amount
    _, _, w1, g1 = draw(teeth, opened, pose(dx=7, dy=-5))
    np.testing.assert_allclose(centroid(w1) - centroid(w0), [7, -5], atol=0.3)
    np.testing.assert_allclose(centroid(g1) - centroid(g0), [7, -5], atol=0.3)
    # an in-plane rotation about the pose origin rotates them
    p = pose(deg=10)
    _, _, w2, g2 = draw(teeth, opened, p)
    o = p[2][:2]
    r2 = rot_z(10)[:2, :2]
    for m0, m2 in ((w0, w2), (g0, g2)):
        np.testing.assert_allclose(centroid(m2), r2 @ (centroid(m0) - o) + o, atol=0.6)


def test_lower_billboard_follows_the_jaw_and_upper_stays(teeth_setup):
    track, opened, teeth = teeth_setup
    _, m0, w0, g0 = draw(teeth, opened, pose())
    wider = open_mouth(opened, 0.25)
    _, m1, w1, g1 = draw(teeth, wider, pose())
    np.testing.assert_allclose(centroid(w1) - centroid(w0), [0, 0], atol=0.3)
    np.testing.assert_allclose(centroid(g1) - centroid(g0), [0, 0.25 * SCALE], atol=0.3)
    assert m1.sum() > m0.sum()


def test_cavity_fills_the_polygon_darker_in_the_middle():
    poly = np.array([[40, 50], [70, 40], [100, 50], [100, 60], [70, 72], [40, 60]], float)
    rgb, mask = draw_cavity((H, W), poly, np.array([0.2, 0.1, 0.1]), rim_colour=np.array([0.5, 0.3, 0.3]),
                            dilate_px=0)
    assert np.array_equal(mask, polygon_mask(poly, (H, W)))
    assert not rgb[~mask].any()
    assert rgb[56, 70, 0] < rgb[51, 41, 0]


# --- render_interior ------------------------------------------------------------------------------------------------

def test_render_interior_writes_only_its_mask_in_both_modes(teeth_setup):
    track, opened, teeth = teeth_setup
    assert DEFAULT_MODE in INTERIOR_MODES
    p = pose(dx=3)
    poly = inner_lip_polygon(project(opened, *p))
    frame = skin_frame((150, 120, 110))
    for mode in INTERIOR_MODES:
        out = render_interior(frame, synth_inner_lip_px=poly, opening=teeth.opening, mode=mode, teeth=teeth,
                              synth_canonical=opened, rotation=p[0], scale=p[1], translation=p[2],
                              retrieved_frame=teeth_frame(track.landmarks[0]),
                              retrieved_inner_lip_px=inner_lip_polygon(track.landmarks[0]),
                              retrieved_opening=teeth.opening)
        assert out.mask.any()
        assert out.mask[polygon_mask(poly, (H, W))].all()
        assert np.array_equal(out.frame[~out.mask], frame[~out.mask])
        # the white upper marker shows in both modes
        assert (out.frame[out.mask].min(axis=1) > 200).sum() >= 4
        assert out.mask.sum() <= polygon_mask(poly, (H, W), dilate_px=1).sum()


def test_a_known_surround_luma_gives_the_same_interior(teeth_setup):
    from vdub_studio.render.interior import surround_luma

    track, opened, teeth = teeth_setup
    poly = inner_lip_polygon(project(opened, *pose(dx=3)))
    # the retrieved frame is lit differently from the frame drawn into: the gain follows the surround
    src = teeth_frame(track.landmarks[0])
    src = np.clip(src.astype(int) * 0.8, 0, 255).astype(np.uint8)
    src_poly = inner_lip_polygon(track.landmarks[0])
    frame = skin_frame((150, 120, 110))
    lum = surround_luma(src, src_poly)
    assert lum == pytest.approx(float(np.array([190, 140, 120]) * 0.8 @ [0.299, 0.587, 0.114]), abs=1.0)
    kw = dict(synth_inner_lip_px=poly, opening=teeth.opening, mode="retrieved", retrieved_frame=src,
              retrieved_inner_lip_px=src_poly, retrieved_opening=teeth.opening)
    a = render_interior(frame, **kw)
    b = render_interior(frame, retrieved_luma=lum, **kw)
    assert a.gain != 1.0 and a.gain == b.gain
    assert np.array_equal(a.frame, b.frame) and np.array_equal(a.mask, b.mask)


@pytest.mark.parametrize("dx", [3.0, -95.0])  # the second puts the source mouth at the frame's edge
def test_a_retrieved_crop_draws_the_same_interior_as_its_frame(teeth_setup, dx):
    from vdub_studio.render.interior import retrieved_crop, surround_luma

    track, opened, teeth = teeth_setup
    src_poly = inner_lip_polygon(project(opened, *pose(dx=dx)))
    src = np.zeros((H, W, 3), np.uint8)
    src[:] = (190, 140, 120)
    src[polygon_mask(src_poly, (H, W))] = (60, 20, 20)
    src[::7] = 250  # structure that a shifted crop would move
    poly = inner_lip_polygon(project(opened, *pose(dx=5)))
    frame = skin_frame((150, 120, 110))
    crop, crop_poly = retrieved_crop(src, src_poly)
    assert crop.shape[0] < H and crop.shape[1] < W
    kw = dict(synth_inner_lip_px=poly, opening=teeth.opening, mode="retrieved", retrieved_opening=teeth.opening)
    a = render_interior(frame, retrieved_frame=src, retrieved_inner_lip_px=src_poly, **kw)
    b = render_interior(frame, retrieved_frame=crop, retrieved_inner_lip_px=crop_poly,
                        retrieved_luma=surround_luma(crop, crop_poly), **kw)
    assert a.mask.any()
    assert a.gain == b.gain and np.array_equal(a.frame, b.frame) and np.array_equal(a.mask, b.mask)


def test_render_interior_validates_its_inputs(teeth_setup):
    track, opened, teeth = teeth_setup
    poly = inner_lip_polygon(track.landmarks[0])
    frame = skin_frame()
    with pytest.raises(ValueError, match="mode"):
        render_interior(frame, synth_inner_lip_px=poly, opening=0.2, mode="teeth")
    with pytest.raises(ValueError, match="retrieved_frame"):
        render_interior(frame, synth_inner_lip_px=poly, opening=0.2, mode="retrieved")
    with pytest.raises(ValueError, match="teeth"):
        render_interior(frame, synth_inner_lip_px=poly, opening=0.2, mode="proxies")
    with pytest.raises(ValueError, match="synth_inner_lip_px"):
        render_interior(frame, synth_inner_lip_px=poly[:10], opening=0.2, mode="retrieved")
    with pytest.raises(ValueError, match="uint8"):
        render_interior(frame.astype(float), synth_inner_lip_px=poly, opening=0.2)
    assert len(INNER_LIPS) == 20


def test_render_interior_at_the_frame_edge_writes_inside_the_frame_only(rest):
    p = pose(dx=-W / 2 + 3)  # the mouth straddles the left edge
    lm = to_px(open_mouth(rest, 0.8), p)
    poly = inner_lip_polygon(lm)
    assert poly[:, 0].min() < 0 < poly[:, 0].max()
    frame = skin_frame()
    src = teeth_frame(to_px(open_mouth(rest, 0.8), pose()))
    out = render_interior(frame, synth_inner_lip_px=poly, opening=0.2, retrieved_frame=src,
                          retrieved_inner_lip_px=inner_lip_polygon(to_px(open_mouth(rest, 0.8), pose())))
    assert out.mask.shape == (H, W) and out.mask.any()
    assert np.array_equal(out.mask, polygon_mask(poly, (H, W), dilate_px=1))
    assert np.array_equal(out.frame[~out.mask], frame[~out.mask])


def test_interior_fill_draws_the_same_in_a_crop(teeth_setup):
    from vdub_studio.render.interior import interior_fill

    track, opened, teeth = teeth_setup
    p = pose(dx=2)
    poly = inner_lip_polygon(project(opened, *p))
    frame = skin_frame((150, 120, 110))
    for mode in INTERIOR_MODES:
        kw = dict(synth_inner_lip_px=poly, opening=teeth.opening, mode=mode, teeth=teeth, synth_canonical=opened,
                  rotation=p[0], scale=p[1], translation=p[2], retrieved_frame=teeth_frame(track.landmarks[0]),
                  retrieved_inner_lip_px=inner_lip_polygon(track.landmarks[0]), retrieved_opening=teeth.opening)
        whole = render_interior(frame, **kw)
        x0, y0, x1, y1 = 60, 50, 200, 190
        filled, mask = interior_fill(**kw)(frame[y0:y1, x0:x1].copy(), (x0, y0))
        assert mask.any() and np.array_equal(mask, whole.mask[y0:y1, x0:x1])
        assert np.abs(filled.astype(int) - whole.frame[y0:y1, x0:x1]).max() <= 1
