"""The synthesised mouth's retrieval features, computed a chunk of meshes at a time (long shots)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from vdub_studio.capture import canonical_mesh
from vdub_studio.pipeline.motion import synthesised_mouth_features
from vdub_studio.synthesis.retrieval import mouth_features, mouth_region_indices


def _shot(f: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    rest = canonical_mesh().vertices
    # a mouth that opens and closes: the rest mesh plus smooth per-frame offsets
    phase = np.cumsum(rng.normal(size=f)) * 0.3
    geo = rest[None] + np.sin(phase)[:, None, None] * rng.normal(size=(1, *rest.shape)) * 0.1
    geo = geo + rng.normal(size=(f, *rest.shape)) * 0.01
    calls = []

    def synthesised_geometry(frames=None):
        part = geo[frames if frames is not None else slice(None)]
        calls.append(part.shape[0])
        return part

    motion = SimpleNamespace(enforcement=SimpleNamespace(beta=np.zeros((f, 52))),
                             synthesised_geometry=synthesised_geometry)
    return geo, motion, calls


def test_chunked_features_equal_the_whole_projection_and_hold_one_chunk():
    geo, motion, calls = _shot(130)
    idx = mouth_region_indices(canonical_mesh().vertices)
    pca = mouth_features(geo[:, idx])
    whole = mouth_features(geo[:, idx], basis=pca).features
    got = synthesised_mouth_features(motion, pca, chunk=32)
    np.testing.assert_allclose(got, whole, rtol=0, atol=1e-9 * np.abs(whole).max())
    assert calls == [32, 32, 32, 32, 2]          # never more than one chunk of meshes at a time
    calls.clear()
    part = synthesised_mouth_features(motion, pca, slice(40, 75), chunk=16)
    np.testing.assert_allclose(part, whole[40:75], rtol=0, atol=1e-9 * np.abs(whole).max())
    assert calls == [16, 16, 3]
    # a shot shorter than a chunk is projected in one piece, exactly as before
    calls.clear()
    np.testing.assert_array_equal(synthesised_mouth_features(motion, pca), whole)
    assert calls == [130]
