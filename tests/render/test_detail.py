"""Detail bank: stored ratios, random access, temporal Gaussian blending."""

from __future__ import annotations

import numpy as np
import pytest

from vdub_studio.render.detail import DetailBank, gaussian_window, retrieved_detail
from vdub_studio.render.lighting import sh_basis


def make_obs(n, s, rng):
    nrm = np.zeros((s, s, 3), np.float32)
    nrm[..., 2] = -1.0
    albedo = rng.uniform(0.3, 0.8, (s, s, 3)).astype(np.float32)
    sh = np.zeros((9, 3), np.float32)
    sh[0] = 1 / 0.28209479
    details = rng.uniform(0.7, 1.3, (n, s, s, 3)).astype(np.float32)
    shading = sh_basis(nrm) @ sh
    obs = [(t, albedo * shading * details[t], np.ones((s, s), bool), nrm) for t in range(n) if t != 3]
    return albedo, sh, details, obs


def test_bank_stores_the_ratio_inside_the_region_and_one_elsewhere(tmp_path):
    rng = np.random.default_rng(0)
    s, n = 16, 6
    albedo, sh, details, obs = make_obs(n, s, rng)
    region = np.zeros((s, s), bool)
    region[8:14, 3:12] = True
    bank = DetailBank.build(iter(obs), n_frames=n, albedo=albedo, sh=sh, region=region, path=tmp_path / "d.f16")
    assert bank.crop == (3, 8, 12, 14)
    assert bank.present.tolist() == [True, True, True, False, True, True]
    d = bank.get(2)
    np.testing.assert_allclose(d[8:14, 3:12], details[2, 8:14, 3:12], rtol=2e-3)
    assert np.all(d[:8] == 1) and np.all(bank.get(3) == 1) and np.all(bank.get(99) == 1)
    # blending is the weighted mean; a missing frame counts as 1
    b = bank.blend(np.array([1, 3]), np.array([3.0, 1.0]))
    np.testing.assert_allclose(b[8:14, 3:12], (3 * details[1, 8:14, 3:12] + 1) / 4, rtol=3e-3)
    bank.close()


def test_temporary_bank_file_is_removed_on_close():
    rng = np.random.default_rng(1)
    albedo, sh, _, obs = make_obs(3, 8, rng)
    bank = DetailBank.build(iter(obs), n_frames=3, albedo=albedo, sh=sh, region=np.ones((8, 8), bool))
    path = bank.path
    assert path.exists()
    bank.close()
    assert not path.exists()


def test_retrieved_detail_smooths_over_output_time(tmp_path):
    rng = np.random.default_rng(2)
    s, n = 8, 7
    albedo, sh, details, obs = make_obs(n, s, rng)
    obs = [(t, *rest) for t, *rest in obs] + [(3, albedo * details[3], np.ones((s, s), bool), obs[0][3])]
    with DetailBank.build(iter(obs), n_frames=n, albedo=albedo, sh=sh, region=np.ones((s, s), bool),
                          path=tmp_path / "d.f16") as bank:
        retrieved = np.array([6, 5, 4, 3, 2, 1, 0])
        get = retrieved_detail(bank, retrieved)
        w = gaussian_window()
        assert len(w) == 5 and w.sum() == pytest.approx(1.0) and w[2] == w.max()
        expect = sum(wk * details[retrieved[t]] for wk, t in zip(w, range(1, 6)))
        np.testing.assert_allclose(get(3), expect, rtol=3e-3)
        # at the ends the window is clamped to the shot
        expect0 = sum(wk * details[retrieved[max(t, 0)]] for wk, t in zip(w, range(-2, 3)))
        np.testing.assert_allclose(get(0), expect0, rtol=3e-3)


def test_bank_rejects_an_empty_region():
    with pytest.raises(ValueError, match="empty"):
        DetailBank.build(iter([]), n_frames=2, albedo=np.ones((4, 4, 3)), sh=np.zeros((9, 3)),
                         region=np.zeros((4, 4), bool))
