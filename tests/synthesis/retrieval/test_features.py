"""Mouth PCA features: variance kept, shared basis, retrieval units."""

from __future__ import annotations

import numpy as np
import pytest

from vdub_studio.core.errors import VdubError
from vdub_studio.synthesis.retrieval import MOTION_UNIT, mouth_features, mouth_region_indices, solve_retrieval
from vdub_studio.core.face_geometry import LIP_INDICES


def _mouth(rng, f, m=30, rank=6, cm=0.3, speech=None):
    """Talking-mouth-like geometry: a smooth low-rank motion of m points, in cm.

    ``speech`` (a Generator) draws another utterance of the same mouth.
    """
    base = rng.normal(size=(m, 3))
    modes = rng.normal(size=(rank, m, 3)) * np.linspace(1.0, 0.05, rank)[:, None, None]
    src = speech or rng
    t = np.arange(f)
    freq = src.uniform(0.1, 0.5, size=rank)
    phase = src.uniform(0, 2 * np.pi, size=rank)
    coef = np.sin(t[:, None] * freq[None, :] + phase[None, :])
    coef += src.normal(size=coef.shape) * 0.05
    return base + cm * np.einsum("fr,rmd->fmd", coef, modes)


@pytest.mark.parametrize("variance", [0.9, 0.99, 0.999])
def test_pca_keeps_requested_variance(variance):
    rng = np.random.default_rng(1)
    geo = _mouth(rng, 200)
    pca = mouth_features(geo, variance=variance)
    X = geo.reshape(200, -1)
    Xc = X - X.mean(axis=0)
    recon = (pca.features / pca.scale) @ pca.components
    kept = 1.0 - np.sum((Xc - recon) ** 2) / np.sum(Xc**2)
    assert kept >= variance - 1e-9
    assert pca.explained_total == pytest.approx(kept, rel=1e-9)
    # the fewest components that reach it
    if pca.n_components > 1:
        assert pca.explained[:-1].sum() < variance
    np.testing.assert_allclose(pca.components @ pca.components.T, np.eye(pca.n_components), atol=1e-10)


def test_units_fix_the_median_motion():
    rng = np.random.default_rng(2)
    geo = _mouth(rng, 150)
    pca = mouth_features(geo)
    motion = np.median(np.linalg.norm(np.diff(pca.features, axis=0), axis=1))
    assert motion == pytest.approx(MOTION_UNIT)
    # units do not depend on the input unit: cm and mm give the same features
    pca_mm = mouth_features(geo * 10.0)
    np.testing.assert_allclose(np.abs(pca_mm.features), np.abs(pca.features), rtol=1e-8, atol=1e-8)


def test_source_projected_with_target_basis():
    rng = np.random.default_rng(3)
    target = _mouth(rng, 120)
    source = target[::-1][:80] + rng.normal(size=(80, 30, 3)) * 0.001
    pca = mouth_features(target)
    P_S = pca.project(source)
    again = mouth_features(source, basis=pca)
    np.testing.assert_allclose(again.features, P_S)
    assert again.scale == pca.scale and again.mean is not None
    np.testing.assert_array_equal(again.components, pca.components)
    # flattened input gives the same features as (f, m, 3)
    np.testing.assert_allclose(pca.project(source.reshape(80, -1)), P_S)
    # a source that replays the target retrieves (nearly) those target frames
    r = solve_retrieval(pca.features, P_S)
    assert np.mean(np.abs(r.indices - np.arange(119, 39, -1)) <= 2) > 0.8


def test_units_avoid_the_freeze():
    """In retrieval units a moving source is not matched by one frozen target frame."""
    rng = np.random.default_rng(4)
    target = _mouth(rng, 200)
    source = _mouth(np.random.default_rng(4), 150, speech=np.random.default_rng(5))
    pca = mouth_features(target)
    r = solve_retrieval(pca.features, pca.project(source))
    assert r.repeat_fraction < 0.95
    assert len(np.unique(r.indices)) > 5
    # the trap this unit avoids: raw centimetres freeze on very few frames
    raw = solve_retrieval(pca.features / pca.scale, pca.project(source) / pca.scale)
    assert raw.repeat_fraction > r.repeat_fraction


def test_static_target_falls_back_to_spread():
    rng = np.random.default_rng(6)
    geo = np.repeat(_mouth(rng, 20)[:1], 40, axis=0)
    geo[::10] += 0.2  # a few isolated poses, no steady motion
    pca = mouth_features(geo)
    assert np.all(np.isfinite(pca.features))
    assert pca.scale > 0


def test_bad_geometry_raises():
    with pytest.raises(VdubError, match="NaN"):
        mouth_features(np.full((4, 3, 3), np.nan))
    with pytest.raises(VdubError, match="shape"):
        mouth_features(np.zeros((4,)))
    with pytest.raises(VdubError, match="variance"):
        mouth_features(np.zeros((4, 3, 3)), variance=1.5)
    pca = mouth_features(np.random.default_rng(0).normal(size=(10, 3, 3)))
    with pytest.raises(VdubError, match="coordinates"):
        pca.project(np.zeros((4, 2, 3)))


def test_mouth_region_contains_lips_and_neighbours():
    rng = np.random.default_rng(7)
    V = rng.normal(size=(468, 3)) * 5.0
    V[list(LIP_INDICES)] = rng.normal(size=(len(LIP_INDICES), 3)) * 0.5
    region = mouth_region_indices(V, radius=0.5)
    assert set(LIP_INDICES) <= set(region.tolist())
    d = np.linalg.norm(V[:, None] - V[list(LIP_INDICES)][None], axis=2).min(axis=1)
    np.testing.assert_array_equal(region, np.flatnonzero(d <= 0.5))
