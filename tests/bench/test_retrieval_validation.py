"""The retrieval validation (paper 7.2): helpers, a synthetic case with a known answer, the real pair."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from tests.integration.conftest import tracked  # noqa: F401  (the shared capture fixture)
from vdub_studio.bench import BENCHMARKS, load
from vdub_studio.bench.retrieval_validation import (
    Clip,
    Layout,
    MouthViews,
    compare,
    frame_similarity,
    paired_difference,
)
from vdub_studio.core.errors import VdubError
from vdub_studio.core.performance import FaceTrack
from vdub_studio.pipeline.metrics import psnr
from vdub_studio.synthesis.retrieval import retrieval_energy, solve_retrieval
from vdub_studio.synthesis.retrieval.validation import (
    closest_in_time,
    colour_stats,
    fit_similarity_2d,
    match_colour,
    nearest_features,
    psnr_matrix,
    retrieve_strategies,
    step_fractions,
)

# --- helpers -------------------------------------------------------------------------------


def test_closest_in_time_spans_the_target():
    idx = closest_in_time(50, 20)
    assert idx[0] == 0 and idx[-1] == 49
    assert np.all(np.diff(idx) > 0)
    assert closest_in_time(10, 10).tolist() == list(range(10))
    with pytest.raises(VdubError):
        closest_in_time(0, 5)


def test_nearest_features_is_the_optimum_without_motion_and_frame_terms():
    rng = np.random.default_rng(1)
    T, S = rng.normal(size=(40, 3)) * 100, rng.normal(size=(25, 3)) * 100
    near = nearest_features(T, S)
    exact = solve_retrieval(T, S, w_m=0.0, w_f=0.0).indices
    assert retrieval_energy(T, S, near, w_m=0.0, w_f=0.0) == pytest.approx(
        retrieval_energy(T, S, exact, w_m=0.0, w_f=0.0))
    assert np.array_equal(near, np.argmin(np.linalg.norm(S[:, None] - T[None], axis=2), axis=1))


def test_full_strategy_has_the_lowest_full_energy():
    rng = np.random.default_rng(2)
    T = np.cumsum(rng.normal(size=(60, 4)) * 60, axis=0)
    S = T[::-1][10:50] + rng.normal(size=(40, 4)) * 20
    picks = retrieve_strategies(T, S)
    energies = {k: retrieval_energy(T, S, v) for k, v in picks.items()}
    assert energies["full"] <= min(energies.values()) + 1e-6
    # + motion is optimal for its own energy (w_f = 0) among the four
    mot = {k: retrieval_energy(T, S, v, w_f=0.0) for k, v in picks.items()}
    assert mot["pca_motion"] <= min(mot.values()) + 1e-6


def test_step_fractions():
    s = step_fractions([3, 3, 4, 9, 9, 2])
    assert s["repeat"] == pytest.approx(0.4) and s["advance"] == pytest.approx(0.2)
    assert s["jump"] == pytest.approx(0.4) and s["distinct"] == pytest.approx(4 / 6, abs=1e-4)


def test_fit_similarity_2d_recovers_a_similarity():
    rng = np.random.default_rng(3)
    src = rng.normal(size=(12, 2))
    ang, s, t = 0.4, 2.5, np.array([7.0, -3.0])
    R = np.array([[math.cos(ang), -math.sin(ang)], [math.sin(ang), math.cos(ang)]])
    M = fit_similarity_2d(src, s * src @ R.T + t)
    assert np.allclose(M[:, :2], s * R) and np.allclose(M[:, 2], t)
    with pytest.raises(VdubError):
        fit_similarity_2d(np.ones((4, 2)), np.zeros((4, 2)))


def test_colour_match_uses_whole_clip_statistics():
    rng = np.random.default_rng(4)
    a = rng.uniform(50, 200, size=(5, 6, 7, 3))
    b = 0.5 * a + 30 + rng.normal(size=a.shape)
    mask = np.ones((6, 7), bool)
    out = match_colour(b, colour_stats(b, mask), colour_stats(a, mask))
    mean, std = colour_stats(out, mask)
    ma, sa = colour_stats(a, mask)
    assert np.allclose(mean, ma, atol=1e-3) and np.allclose(std, sa, rtol=1e-3)
    # one affine per clip: frames keep their differences (not normalised one by one)
    assert not np.allclose(out[0].mean(), out[1].mean(), atol=1e-3)


def test_psnr_matrix_matches_metrics_psnr():
    rng = np.random.default_rng(5)
    C = rng.integers(0, 256, size=(3, 8, 9, 3)).astype(np.uint8)
    T = rng.integers(0, 256, size=(4, 8, 9, 3)).astype(np.uint8)
    mask = rng.uniform(size=(8, 9)) > 0.3
    table = psnr_matrix(C, T, mask)
    assert table.shape == (3, 4)
    for i in range(3):
        for j in range(4):
            assert table[i, j] == pytest.approx(psnr(C[i], T[j], mask))
    assert math.isinf(psnr_matrix(C[:1], C[:1], mask)[0, 0])


def test_paired_difference_block_error():
    a = np.array([30.0, 31.0, 32.0, 33.0, 34.0, 30.0, 31.0, 32.0, 33.0, 34.0])
    d = paired_difference(a, a - 1.0, block=5)
    assert d == {"mean": 1.0, "se": 0.0}
    rng = np.random.default_rng(6)
    noisy = paired_difference(rng.normal(size=200), np.zeros(200))
    assert abs(noisy["mean"]) < 3 * noisy["se"] and 0.03 < noisy["se"] < 0.15
    assert math.isnan(paired_difference(a[:5], a[:5])["se"])


def test_frame_similarity_follows_the_pose_only():
    rest = np.array([[-2.0, 0.0, 0.0], [2.0, 0.0, 0.0], [0.0, 1.0, 0.5], [0.0, -1.0, 0.2]])
    ref = np.stack([(rest[:, 0] + 3) * 10, (2 - rest[:, 1]) * 10], axis=1)
    layout = Layout(region=np.arange(4), anchor_rest=rest, anchor_ref=ref, crop_size=(60, 40),
                    texture_space=None, uv_box=(0, 0, 1, 1), uv_mask=np.ones((1, 1), bool))
    flip = np.diag([1.0, -1.0, -1.0])  # canonical y up -> pixels y down
    track = _track(np.zeros((1, 4, 3)), scale=5.0, rotation=flip, translation=(100.0, 80.0, 0.0))
    M = frame_similarity(track, 0, layout)
    px = 5.0 * rest[:, :2] * [1, -1] + [100.0, 80.0]
    assert np.allclose(px @ M[:, :2].T + M[:, 2], ref)


# --- pose normalisation through a real (encoded) video --------------------------------------


def _plane_mesh():
    """A flat 26 x 18 = 468-vertex "face" (cm, y up) with UVs and a Delaunay triangulation."""
    from scipy.spatial import Delaunay

    gx, gy = np.meshgrid(np.linspace(-4.0, 4.0, 26), np.linspace(-3.0, 3.0, 18))
    rest = np.stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)], axis=1)
    uv = np.stack([(rest[:, 0] + 4) / 8, (3 - rest[:, 1]) / 6], axis=1)
    return rest, uv, Delaunay(uv).simplices.astype(np.int32)


def _face_image(ppc: float, size=(96, 80)) -> np.ndarray:
    """The canonical plane drawn frontally: cm (x, y) -> pixel (x * ppc + 48, 40 - y * ppc)."""
    w, h = size
    img = np.zeros((h, w, 3), np.uint8) + np.array([190, 140, 110], np.uint8)
    cv2.ellipse(img, (w // 2, h // 2), (int(2.2 * ppc), int(0.9 * ppc)), 0, 0, 360, (150, 50, 60), -1)
    cv2.ellipse(img, (w // 2, h // 2), (int(1.6 * ppc), int(0.4 * ppc)), 0, 0, 360, (30, 10, 10), -1)
    cv2.line(img, (w // 2 - int(3 * ppc), h // 2 - int(2 * ppc)), (w // 2 + int(3 * ppc), h // 2 - int(2 * ppc)),
             (90, 60, 40), 2)
    return cv2.GaussianBlur(img, (0, 0), 0.7)


def test_extract_views_normalises_the_pose(tmp_path):
    from vdub_studio.bench.retrieval_validation import extract_views
    from vdub_studio.media import VideoWriter
    from vdub_studio.render.texture import TextureSpace
    from vdub_studio.synthesis.retrieval.validation import fit_similarity_2d

    rest, uv, tris = _plane_mesh()
    ppc_ref, box = 8.0, (-3.0, 1.5, 3.0, -1.5)  # crop: x0, y_top, x1, y_bottom in cm
    anchor_ref = np.stack([(rest[:, 0] - box[0]) * ppc_ref, (box[1] - rest[:, 1]) * ppc_ref], axis=1)
    layout = Layout(region=np.arange(468), anchor_rest=rest, anchor_ref=anchor_ref,
                    crop_size=(int((box[2] - box[0]) * ppc_ref), int((box[1] - box[3]) * ppc_ref)),
                    texture_space=TextureSpace.build(uv, tris, size=64), uv_box=(8, 8, 56, 56),
                    uv_mask=np.ones((48, 48), bool))
    face_ppc = 12.0
    face = _face_image(face_ppc)
    # canonical cm -> face image pixels, as a 2x3 similarity
    to_face = fit_similarity_2d(rest[:, :2], np.stack([rest[:, 0] * face_ppc + 48, 40 - rest[:, 1] * face_ppc], 1))
    poses = [(7.0, 0.0, (80.0, 60.0)), (9.0, 0.25, (100.0, 70.0)), (6.0, -0.3, (70.0, 55.0))]
    flip = np.diag([1.0, -1.0, -1.0])
    W, H = 176, 128
    canon, rots, scales, trans, lms = [], [], [], [], []
    path = tmp_path / "poses.mp4"
    with VideoWriter(path, fps=25, width=W, height=H, crf=0) as writer:
        for s, ang, (tx, ty) in poses:
            Rz = np.array([[np.cos(ang), -np.sin(ang), 0], [np.sin(ang), np.cos(ang), 0], [0, 0, 1]])
            R = Rz @ flip
            px = s * rest @ R.T + [tx, ty, 0.0]
            # the frame: the face image warped so that canonical points land on ``px``
            face_to_frame = fit_similarity_2d(rest[:, :2] @ to_face[:, :2].T + to_face[:, 2], px[:, :2])
            writer.write(cv2.warpAffine(face, face_to_frame, (W, H), flags=cv2.INTER_LINEAR,
                                        borderMode=cv2.BORDER_REPLICATE))
            canon.append(rest)
            rots.append(R)
            scales.append(s)
            trans.append([tx, ty, 0.0])
            lm = np.zeros((478, 3))
            lm[:468] = px
            lms.append(lm)
    f = len(poses)
    lm = np.asarray(lms, np.float32)
    track = FaceTrack(
        fps=25.0, width=W, height=H, landmarks=lm, raw_landmarks=lm, blendshapes=np.zeros((f, 52), np.float32),
        transforms=np.tile(np.eye(4, dtype=np.float32), (f, 1, 1)), valid=np.ones(f, bool),
        interpolated=np.zeros(f, bool), confidence=np.ones(f, np.float32), canonical=np.asarray(canon),
        rotation=np.asarray(rots), scale=np.asarray(scales), translation=np.asarray(trans),
        face_count=np.ones(f, np.int16),
    )
    views = extract_views(path, track, layout)
    assert views.frames.tolist() == [0, 1, 2]
    assert views.crop.shape == (3, layout.crop_size[1], layout.crop_size[0], 3)
    assert views.crop_valid.all() and views.uv_valid.all()
    # the same mouth seen in three poses: after normalisation the crops (and texels) agree
    ok = np.ones(views.crop.shape[1:3], bool)
    pair = psnr_matrix(views.crop, views.crop, ok)
    assert pair[np.triu_indices(3, 1)].min() > 28.0, pair
    tex = psnr_matrix(views.uv, views.uv, np.ones(views.uv.shape[1:3], bool))
    assert tex[np.triu_indices(3, 1)].min() > 28.0, tex
    # and they show the mouth: the dark interior sits in the middle of the crop
    h, w = views.crop.shape[1:3]
    assert views.crop[:, h // 2, w // 2].mean() < 80 < views.crop[:, 2, 2].mean()


# --- a synthetic validation with a known answer ---------------------------------------------

SKIN = np.array([200.0, 150.0, 120.0])
LIPS = np.array([150.0, 60.0, 60.0])
INSIDE = np.array([40.0, 15.0, 15.0])


def _track(canonical, *, scale=1.0, rotation=None, translation=(0.0, 0.0, 0.0)) -> FaceTrack:
    f = len(canonical)
    can = np.zeros((f, 468, 3), np.float32)
    can[:, : canonical.shape[1]] = canonical
    lm = np.zeros((f, 478, 3), np.float32)
    rot = np.eye(3) if rotation is None else rotation
    return FaceTrack(
        fps=25.0, width=64, height=48, landmarks=lm, raw_landmarks=lm,
        blendshapes=np.zeros((f, 52), np.float32), transforms=np.tile(np.eye(4, dtype=np.float32), (f, 1, 1)),
        valid=np.ones(f, bool), interpolated=np.zeros(f, bool), confidence=np.ones(f, np.float32),
        canonical=can, rotation=np.tile(rot.astype(np.float32), (f, 1, 1)),
        scale=np.full(f, scale, np.float32), translation=np.tile(np.asarray(translation, np.float32), (f, 1)),
        face_count=np.ones(f, np.int16),
    )


def _mouth_geometry(opening: np.ndarray, width: np.ndarray) -> np.ndarray:
    """Eight lip landmarks (cm): corners move with ``width``, the lower lip with ``opening``."""
    base = np.array([[-2.5, 0, 0], [2.5, 0, 0], [-1, 0.4, 0], [1, 0.4, 0], [0, 0.5, 0],
                     [-1, -0.4, 0], [1, -0.4, 0], [0, -0.5, 0]], float)
    geo = np.repeat(base[None], len(opening), axis=0)
    geo[:, :2, 0] *= (1.0 + 0.3 * width)[:, None]
    geo[:, 5:, 1] -= 1.5 * opening[:, None]
    return geo


def _render(opening: float, width: float, rng, *, gain=1.0, offset=0.0, size=(40, 32)) -> np.ndarray:
    w, h = size
    img = np.zeros((h, w, 3)) + SKIN
    centre = (w // 2, 10)
    axes = (int(round(10 + 4 * width)), int(round(3 + 12 * opening)))
    cv2.ellipse(img, (centre[0], centre[1] + axes[1] // 2), (axes[0], axes[1] // 2 + 3), 0, 0, 360, LIPS.tolist(), -1)
    cv2.ellipse(img, (centre[0], centre[1] + axes[1] // 2), (max(axes[0] - 3, 1), max(axes[1] // 2, 1)),
                0, 0, 360, INSIDE.tolist(), -1)
    img = gain * img + offset + rng.normal(scale=2.0, size=img.shape)
    return np.clip(img, 0, 255).astype(np.float32)


def _clip(name, opening, width, rng, **look) -> Clip:
    f = len(opening)
    crops = np.stack([_render(o, w, rng, **look) for o, w in zip(opening, width)])
    views = MouthViews(frames=np.arange(f), crop=crops, crop_valid=np.ones(crops.shape[:3], bool),
                       uv=crops.copy(), uv_valid=np.ones(crops.shape[:3], bool))
    return Clip(name=name, track=_track(_mouth_geometry(opening, width)), views=views)


def _synthetic_case():
    rng = np.random.default_rng(7)
    n = 60
    t = np.arange(n)
    opening = 0.5 + 0.45 * np.sin(t / 3.1) * np.cos(t / 11.0)
    width = 0.5 + 0.4 * np.sin(t / 4.3 + 1.0)
    # the control replays two stretches of the target's mouth, in a different order
    truth = np.concatenate([np.arange(30, 50), np.arange(5, 25)])
    target = _clip("target", opening, width, rng, gain=0.85, offset=12.0)  # other lighting
    control = _clip("control", opening[truth], width[truth], rng)
    uv_mask = np.ones((32, 40), bool)
    uv_mask[14:18] = False  # a stand-in for the mouth-opening strip
    layout = Layout(region=np.arange(8), anchor_rest=np.zeros((8, 3)), anchor_ref=np.zeros((8, 2)),
                    crop_size=(40, 32), texture_space=None, uv_box=(0, 0, 40, 32), uv_mask=uv_mask)
    return compare(target, control, layout), truth


@pytest.fixture(scope="module")
def synthetic_case():
    return _synthetic_case()


def test_synthetic_mouth_retrieval_finds_the_matching_frames(synthetic_case):
    res, truth = synthetic_case
    assert res["frames"] == 40 and res["candidates"] == 60
    for strategy in ("pca", "pca_motion"):  # exact copies exist and cost nothing
        assert res["indices"][strategy] == truth.tolist(), strategy
    # the frame term may hold a frame where the mouth barely moves, never more
    full = np.asarray(res["indices"]["full"])
    assert np.mean(full == truth) >= 0.9 and np.abs(full - truth).max() <= 3
    assert np.mean(np.asarray(res["indices"]["closest_in_time"]) == truth) < 0.2
    assert res["steps"]["full"]["jump"] <= 2 / 39 + 1e-3  # the junction, and at most one cut more
    assert res["energy"]["full"] <= min(res["energy"].values())
    assert res["paired"]["full_minus_closest_in_time"]["mean"] > 3.0
    assert [row["w_f"] for row in res["w_f_sweep"]][:1] == [0.0]
    # image-space motion: the retrieved crops change like the control's, cutting at random does not
    assert res["temporal_error"]["full"] < 0.7 * res["temporal_error"]["closest_in_time"]
    assert res["flicker"]["full"] == pytest.approx(res["flicker"]["control"], rel=0.3)


def test_synthetic_psnr_orders_the_strategies(synthetic_case):
    res, _ = synthetic_case
    for measure in ("crop", "uv"):
        for variant in ("raw", "colour_matched"):
            p = res["psnr"][measure][variant]
            assert p["full"] >= p["closest_in_time"] + 3.0, (measure, variant, p)
            assert p["pca_motion"] >= p["closest_in_time"] + 3.0
            assert res["oracle"][measure][variant] >= max(p.values()) - 1e-9
    # the target was recorded under other lighting: the per-clip normalisation recovers it
    assert res["psnr"]["crop"]["colour_matched"]["full"] > res["psnr"]["crop"]["raw"]["full"] + 3.0


def test_registered():
    assert BENCHMARKS["retrieval-validation"] == "vdub_studio.bench.retrieval_validation"
    assert callable(load("retrieval-validation").run)


# --- the real same-person pair -------------------------------------------------------------


@pytest.mark.integration
def test_real_pair_strategies_are_ordered(testdata, tracked):  # noqa: F811
    from vdub_studio.bench.retrieval_validation import PAIR, validate_pair

    clips = [(name, testdata / "video" / name, tracked(name)) for name in PAIR]
    res = validate_pair(*clips)
    strategies = ("closest_in_time", "pca", "pca_motion", "full")
    assert res["frames"] == sum(t.valid.sum() for _, _, t in clips)
    for key in (f"psnr_{s}" for s in strategies):
        assert math.isfinite(res[key]) and 15.0 < res[key] < 50.0, (key, res[key])
    for name, summary in res["summaries"].items():
        assert summary["psnr_full"] >= summary["psnr_closest_in_time"], name
        assert summary["psnr_pca"] >= summary["psnr_closest_in_time"], name
        assert summary["psnr_oracle"] >= max(summary[f"psnr_{s}"] for s in strategies), name
    # the mouth matters: PCA-based retrieval beats ignoring it by a clear margin on the primary measure
    assert min(res["psnr_pca"], res["psnr_full"]) >= res["psnr_closest_in_time"] + 1.0
    assert len(res["directions"]) == 2
    assert res["temporal_error"]["full"] <= res["temporal_error"]["closest_in_time"]
    for run in res["directions"].values():
        assert run["energy"]["full"] <= min(run["energy"].values())
        assert 0.0 <= run["steps"]["full"]["repeat"] < 1.0
