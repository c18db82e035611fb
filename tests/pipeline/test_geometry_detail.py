"""Geometric detail of the retrieved frames added to the synthesised mesh (ShotRenderer)."""

from __future__ import annotations

from types import SimpleNamespace

import av
import numpy as np
import pytest

from vdub_studio.core.performance import ARKIT_NAMES, FaceTrack
from vdub_studio.pipeline.appearance import ShotRenderer
from vdub_studio.render.detail import blend_residuals, keep_opening, model_residual
from vdub_studio.synthesis.face_model import FaceModel, synthesise_geometry
from vdub_studio.core.face_geometry import GAP_PAIRS, inner_lip_gap

N = 8


def tiny_clip(path, n=N):
    with av.open(str(path), "w") as c:
        s = c.add_stream("libx264", rate=25)
        s.width, s.height, s.pix_fmt = 32, 32, "yuv420p"
        for k in range(n):
            img = np.full((32, 32, 3), 20 * k, np.uint8)
            for p in s.encode(av.VideoFrame.from_ndarray(img, format="rgb24")):
                c.mux(p)
        for p in s.encode():
            c.mux(p)
    return path


def model_and_track(rng, n=N):
    names = ARKIT_NAMES[:3]
    model = FaceModel(neutral=rng.normal(size=(468, 3)), shapes=rng.normal(size=(3, 468, 3)), names=names,
                      support=np.ones(3), dropped=(), r2_lips=0.9, r2_all=0.9, ridge=0.0, n_frames=n)
    bs = np.zeros((n, 52), np.float32)
    bs[:, :3] = rng.uniform(0, 1, (n, 3))
    # what the model does not explain: a different detail per frame
    truth = rng.normal(scale=0.05, size=(n, 468, 3))
    canonical = synthesise_geometry(model, bs[:, :3].astype(np.float64)) + truth
    z = np.zeros((n, 478, 3), np.float32)
    interp = np.zeros(n, bool)
    interp[5] = True
    track = FaceTrack(fps=25.0, width=32, height=32, landmarks=z, raw_landmarks=z, blendshapes=bs,
                      transforms=np.tile(np.eye(4, dtype=np.float32), (n, 1, 1)), valid=np.ones(n, bool),
                      interpolated=interp, confidence=np.ones(n, np.float32), canonical=canonical,
                      rotation=np.tile(np.eye(3, dtype=np.float32), (n, 1, 1)), scale=np.ones(n, np.float32),
                      translation=np.zeros((n, 3), np.float32), face_count=np.ones(n, np.int16))
    return model, track, truth


def renderer(tmp_path, model, track, indices, beta, window=1, **kw):
    clip = tiny_clip(tmp_path / "t.mp4")
    doc = SimpleNamespace(params=SimpleNamespace(detail_window=window), events=(), teeth_frame=None)
    enforcement = SimpleNamespace(beta=beta, corrective_shape=None, enforced=np.zeros(len(beta), bool))
    motion = SimpleNamespace(target_model=model, enforcement=enforcement,
                             retrieval=SimpleNamespace(indices=np.asarray(indices)),
                             transfer=SimpleNamespace(coverage=np.ones(len(beta), bool)))
    motion.synthesised_geometry = lambda sl: synthesise_geometry(model, beta[sl])
    return ShotRenderer(doc, track, motion, appearance=None, target=clip, **kw)


def test_model_residual_gives_back_the_tracked_mesh():
    rng = np.random.default_rng(0)
    model, track, truth = model_and_track(rng)
    w = track.weights(model.names)
    res = model_residual(track.canonical, w, model)
    np.testing.assert_allclose(res, truth, atol=1e-5)
    np.testing.assert_allclose(model_residual(track.canonical[2], w[2], model), truth[2], atol=1e-5)
    with pytest.raises(ValueError, match="weights"):
        model_residual(track.canonical, w[:, :2], model)
    with pytest.raises(ValueError, match="canonical"):
        model_residual(track.canonical[:, :10], w, model)


def test_blend_residuals_is_the_weighted_mean_of_those_present():
    a, b = np.zeros((468, 3), np.float32), np.ones((468, 3), np.float32)
    np.testing.assert_allclose(blend_residuals([a, None, b], [1.0, 4.0, 3.0]), 0.75)
    assert blend_residuals([None, None], [1.0, 1.0]) is None


GAP_VERTICES = sorted({v for pair in GAP_PAIRS for v in pair})


def test_self_reenactment_mesh_is_the_tracked_mesh_with_the_synthesised_opening(tmp_path):
    # the actor's own weights and i(t) = t: the synthesised mesh is the tracked one, not the
    # model's, except that the inner-lip gap stays the one the synthesis decided
    rng = np.random.default_rng(1)
    model, track, truth = model_and_track(rng)
    beta = np.asarray(track.weights(model.names), np.float64)
    r = renderer(tmp_path, model, track, np.arange(N), beta)
    other = np.setdiff1d(np.arange(468), GAP_VERTICES)
    try:
        for t in (0, 3, 7):
            x, m = r.synth(t), synthesise_geometry(model, beta[t])
            np.testing.assert_allclose(x[other], track.canonical[t][other], atol=1e-5)
            assert inner_lip_gap(x, normalise=False) == pytest.approx(inner_lip_gap(m, normalise=False), abs=1e-6)
            assert np.abs(x - m).max() > 0.05  # the detail did move the mesh
        r.geometry_detail_enabled = False
        np.testing.assert_allclose(r.synth(3), synthesise_geometry(model, beta[3]), atol=1e-9)
    finally:
        r.close()


def test_keep_opening_moves_only_the_gap_pairs_and_only_along_the_gap():
    rng = np.random.default_rng(4)
    res = rng.normal(scale=0.1, size=(468, 3))
    out = keep_opening(res)
    other = np.setdiff1d(np.arange(468), GAP_VERTICES)
    np.testing.assert_allclose(out[other], res[other], atol=1e-6)
    x = rng.normal(size=(468, 3))
    assert inner_lip_gap(x + out, normalise=False) == pytest.approx(inner_lip_gap(x, normalise=False), abs=1e-6)
    np.testing.assert_allclose(out[:, [0, 2]], res[:, [0, 2]].astype(np.float32), atol=1e-6)  # only y moves
    with pytest.raises(ValueError, match="residual"):
        keep_opening(res[:, :2])


def test_detail_follows_the_retrieved_frames_over_the_window(tmp_path):
    rng = np.random.default_rng(2)
    model, track, truth = model_and_track(rng)
    beta = rng.uniform(0, 1, (N, 3))
    held = np.array([0, 1, 2, 2, 2, 2, 6, 7])  # i(t): a hold, then a cut
    r = renderer(tmp_path, model, track, held, beta, window=1)
    try:
        np.testing.assert_allclose(r.geometry_detail(4), keep_opening(truth[2]), atol=1e-5)
        np.testing.assert_allclose(r.synth(4), synthesise_geometry(model, beta[4]) + keep_opening(truth[2]),
                                   atol=1e-5)
    finally:
        r.close()
    r = renderer(tmp_path, model, track, np.arange(N), beta, window=5)
    try:
        k, wt = r._taps()
        # frame 5 is interpolated (no detail of its own): it drops out of the window of t = 4
        have = [(t, w) for t, w in zip(4 + k, wt) if t != 5]
        want = sum(w * truth[t] for t, w in have) / sum(w for _, w in have)
        np.testing.assert_allclose(r.geometry_detail(4), keep_opening(want), atol=1e-5)
        # at the start of the shot the window is cut
        have = [(t, w) for t, w in zip(k, wt) if t >= 0]
        want = sum(w * truth[t] for t, w in have) / sum(w for _, w in have)
        np.testing.assert_allclose(r.geometry_detail(0), keep_opening(want), atol=1e-5)
    finally:
        r.close()


def test_a_new_model_drops_the_cached_residuals(tmp_path):
    rng = np.random.default_rng(3)
    model, track, truth = model_and_track(rng)
    beta = np.asarray(track.weights(model.names), np.float64)
    r = renderer(tmp_path, model, track, np.arange(N), beta)
    try:
        np.testing.assert_allclose(r.geometry_detail(2), keep_opening(truth[2]), atol=1e-5)
        other = FaceModel(neutral=model.neutral + 1.0, shapes=model.shapes, names=model.names, support=model.support,
                          dropped=(), r2_lips=0.9, r2_all=0.9, ridge=0.0, n_frames=N)
        r.motion.target_model = other
        np.testing.assert_allclose(r.geometry_detail(2), keep_opening(truth[2] - 1.0), atol=1e-5)
    finally:
        r.close()
