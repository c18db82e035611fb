"""Personalised blendshape model: ridge fit, hold-out R^2, mouth mask, geometry."""

from __future__ import annotations

import numpy as np
import pytest

from vdub_studio.core.errors import NoFaceError
from vdub_studio.core.performance import ARKIT_NAMES
from vdub_studio.synthesis.face_model import FaceModel, fit_face_model, mouth_mask, synthesise_geometry
from vdub_studio.core.face_geometry import INNER_LOWER, INNER_UPPER, LIP_INDICES


def _data(rng, synth, f=300, noise=0.0):
    rest = synth.rest(rng)
    shapes = synth.shapes(rng, rest)
    beta = synth.weights(rng, f)
    x = rest + np.tensordot(beta, shapes, axes=(1, 0))
    x = x + rng.normal(scale=noise, size=x.shape) if noise else x
    return rest, shapes, beta, x


def test_fit_recovers_known_model(rng, synth):
    rest, shapes, beta, x = _data(rng, synth)
    model = fit_face_model(synth.track(x, beta), ridge=1e-10)
    assert model.dropped == ("_neutral",)
    assert np.all(model.shapes[0] == 0)
    np.testing.assert_allclose(model.shapes[1:], shapes[1:], atol=1e-4)
    # _neutral is constant, so its (zero) effect is absorbed into n.
    np.testing.assert_allclose(model.neutral, rest, atol=1e-4)
    assert model.r2_lips > 0.9999 and model.r2_all > 0.9999
    assert model.n_frames == 300


def test_default_ridge_and_noise_give_high_but_imperfect_r2(rng, synth):
    _, _, beta, x = _data(rng, synth, noise=0.02)
    model = fit_face_model(synth.track(x, beta))
    assert 0.9 < model.r2_lips < 0.9999
    assert 0.5 < model.r2_all < 0.9999


def test_r2_is_held_out_not_in_sample(rng, synth):
    # Pure noise landmarks: in-sample fitting would report R^2 > 0; held-out R^2 is <= 0.
    rest = synth.rest(rng)
    beta = synth.weights(rng, 200)
    x = rest + rng.normal(scale=0.1, size=(200, 468, 3))
    model = fit_face_model(synth.track(x, beta), holdout=5)
    assert model.r2_lips < 0.0


def test_invalid_frames_are_ignored(rng, synth):
    rest, shapes, beta, x = _data(rng, synth, f=120)
    valid = np.ones(120, bool)
    valid[40:60] = False
    x = x.copy()
    x[40:60] = np.nan
    model = fit_face_model(synth.track(x, beta, valid), ridge=1e-10)
    assert model.n_frames == 100
    np.testing.assert_allclose(model.shapes[25], shapes[25], atol=1e-4)


def test_holdout_zero_skips_r2(rng, synth):
    _, _, beta, x = _data(rng, synth, f=60)
    model = fit_face_model(synth.track(x, beta), holdout=0)
    assert np.isnan(model.r2_lips) and np.isnan(model.r2_all)


def test_too_few_frames_is_a_clear_error(rng, synth):
    _, _, beta, x = _data(rng, synth, f=20)
    valid = np.zeros(20, bool)
    valid[:5] = True
    with pytest.raises(NoFaceError, match="5 usable face frames"):
        fit_face_model(synth.track(x, beta, valid))


def test_synthesise_geometry_matches_model(rng, synth):
    rest, shapes, beta, x = _data(rng, synth, f=10)
    model = synth.model(rest, shapes)
    np.testing.assert_allclose(synthesise_geometry(model, beta), x, atol=1e-12)
    np.testing.assert_allclose(synthesise_geometry(model, beta[3]), x[3], atol=1e-12)
    with pytest.raises(ValueError, match="52 columns"):
        synthesise_geometry(model, beta[:, :10])


def test_mouth_mask_near_and_far(rng, synth):
    rest = synth.rest(rng)
    model = synth.model(rest, synth.shapes(rng, rest))
    mask = mouth_mask(model)
    assert mask.shape == (468,)
    assert mask.min() >= 0.0 and mask.max() <= 1.0
    assert np.all(mask[list(LIP_INDICES)] > 0.99)
    far = np.linalg.norm(rest - [0.0, -4.3, 5.0], axis=1) > 7.0
    assert far.sum() > 20
    assert np.median(mask[far]) < 0.05
    assert mask[1] == pytest.approx(1.0) and mask[4] == pytest.approx(1.0)


def test_mouth_mask_is_median_normalised(rng, synth):
    rest = synth.rest(rng)
    shapes = synth.shapes(rng, rest)
    s = np.linalg.norm(shapes[[ARKIT_NAMES.index(n) for n in ("jawOpen", "mouthClose")]], axis=-1).sum(0)
    model = synth.model(rest, shapes)
    mask = mouth_mask(model, mouth=("jawOpen", "mouthClose"), nose_sigma=1e-6)
    med = np.median(s)
    np.testing.assert_allclose(mask, np.clip(s / med, 0, 1), atol=1e-12)


def test_save_load_round_trip(tmp_path, rng, synth):
    _, _, beta, x = _data(rng, synth, f=60)
    model = fit_face_model(synth.track(x, beta))
    model.save(tmp_path / "m.npz")
    back = FaceModel.load(tmp_path / "m.npz")
    np.testing.assert_array_equal(back.shapes, model.shapes)
    assert back.names == model.names and back.dropped == model.dropped
    assert back.r2_lips == model.r2_lips


def test_model_arrays_are_read_only(rng, synth):
    rest = synth.rest(rng)
    model = synth.model(rest, synth.shapes(rng, rest))
    with pytest.raises(ValueError):
        model.neutral[0, 0] = 1.0
    assert len(INNER_UPPER) == len(INNER_LOWER)


def test_mouth_set_is_the_designs(rng, synth):
    rest = synth.rest(rng)
    model = synth.model(rest, synth.shapes(rng, rest))
    assert len(model.mouth_names) == 28
    assert {"jawOpen", "mouthClose", "cheekPuff", "mouthUpperUpLeft"} <= set(model.mouth_names)
    assert not {"eyeBlinkLeft", "browInnerUp", "noseSneerLeft", "_neutral"} & set(model.mouth_names)


def test_cancelling_stops_the_fit(rng, synth):
    from vdub_studio.core.errors import Cancelled
    from vdub_studio.core.progress import Progress

    _, _, beta, x = _data(rng, synth, f=60)
    p = Progress()
    p.cancel()
    with pytest.raises(Cancelled):
        fit_face_model(synth.track(x, beta), progress=p)
