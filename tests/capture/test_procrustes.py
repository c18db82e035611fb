import numpy as np
import pytest

from tests.capture.capture_synth import rotation
from vdub_studio.capture.procrustes import fit_similarity


def test_recovers_known_similarity_per_frame():
    rng = np.random.default_rng(1)
    x = rng.normal(size=(40, 3))
    rots = np.stack([rotation(0.3, -0.2, 0.1), rotation(-1.0, 0.5, 2.5), rotation(0, 0, 0)])
    scales = np.array([2.5, 0.1, 7.0])
    trans = np.array([[1.0, 2, 3], [-50, 10, 0], [0, 0, 0]])
    y = scales[:, None, None] * np.einsum("fij,nj->fni", rots, x) + trans[:, None]
    sim = fit_similarity(x, y, rng.uniform(0.1, 1, 40))
    np.testing.assert_allclose(sim.rotation, rots, atol=1e-9)
    np.testing.assert_allclose(sim.scale, scales, rtol=1e-9)
    np.testing.assert_allclose(sim.translation, trans, atol=1e-8)
    np.testing.assert_allclose(sim.residual, 0, atol=1e-9)
    np.testing.assert_allclose(np.linalg.det(sim.rotation), 1.0, atol=1e-12)
    np.testing.assert_allclose(sim.invert(y), np.broadcast_to(x, y.shape), atol=1e-9)
    np.testing.assert_allclose(sim.apply(x), y, atol=1e-8)


def test_axis_flip_is_a_proper_rotation():
    """Pixels (y down, z away) vs canonical (y up, z near) differ by a rotation, not a reflection."""
    rng = np.random.default_rng(2)
    x = rng.normal(size=(20, 3))
    y = (3.0 * x @ np.diag([1.0, -1.0, -1.0]).T + 100.0)[None]
    sim = fit_similarity(x, y)
    np.testing.assert_allclose(sim.rotation[0], np.diag([1.0, -1.0, -1.0]), atol=1e-9)


def test_reflection_is_not_fitted_and_shows_as_residual():
    rng = np.random.default_rng(3)
    x = rng.normal(size=(30, 3))
    y = (x * [-1.0, 1.0, 1.0])[None]  # a mirror image
    sim = fit_similarity(x, y)
    assert np.linalg.det(sim.rotation[0]) == pytest.approx(1.0)
    assert sim.residual[0] > 0.1


def test_weights_ignore_a_zero_weight_outlier():
    rng = np.random.default_rng(4)
    x = rng.normal(size=(10, 3))
    y = 2.0 * x + 1.0
    y[0] += 50.0
    w = np.ones(10)
    w[0] = 0.0
    sim = fit_similarity(x, y[None], w)
    assert sim.scale[0] == pytest.approx(2.0)
    np.testing.assert_allclose(sim.translation[0], 1.0, atol=1e-9)


def test_nan_frame_gives_nan_and_others_unaffected():
    x = np.random.default_rng(5).normal(size=(8, 3))
    y = np.stack([x * 2, x * 3])
    y[0, 3] = np.nan
    sim = fit_similarity(x, y)
    assert np.isnan(sim.scale[0]) and np.isnan(sim.rotation[0]).all()
    assert sim.scale[1] == pytest.approx(3.0)


def test_rejects_bad_weights():
    x = np.zeros((4, 3))
    with pytest.raises(ValueError, match="weights"):
        fit_similarity(x, x[None], np.zeros(4))
    with pytest.raises(ValueError, match="shape"):
        fit_similarity(x, x)
