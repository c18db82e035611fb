"""The detail window: one temporal kernel, taps dropped at the shot's ends, the detail ratio recovered."""

from __future__ import annotations

import numpy as np

from vdub_studio.render.detail import blend_details, detail_taps, window_indices
from vdub_studio.render.lighting import sh_basis
from vdub_studio.render.mouth import detail_ratio


def test_the_kernel_is_a_normalised_gaussian_of_sigma_a_quarter_window():
    for w in (1, 3, 5, 9):
        k, wt = detail_taps(w)
        assert k.tolist() == list(range(-(w // 2), w // 2 + 1))
        np.testing.assert_allclose(wt.sum(), 1.0)
        np.testing.assert_allclose(wt, wt[::-1])
    k, wt = detail_taps(5)
    np.testing.assert_allclose(wt[1] / wt[2], np.exp(-0.5 / 1.25 ** 2))


def test_taps_outside_the_shot_drop_out_and_the_rest_renormalise():
    retrieved = np.array([3, 3, 8, 9])
    k, wt = detail_taps(5)
    assert window_indices(retrieved, 0, k) == (-1, -1, 3, 3, 8)
    size, box = 8, (2, 1, 6, 5)
    d = {3: np.full((4, 4, 3), 2.0, np.float32), 8: np.full((4, 4, 3), 4.0, np.float32)}
    key = window_indices(retrieved, 0, k)
    out = blend_details((d.get(j) if j >= 0 else None for j in key), wt, size=size, box=box)
    want = (wt[2] * 2 + wt[3] * 2 + wt[4] * 4) / (wt[2] + wt[3] + wt[4])
    np.testing.assert_allclose(out[1:5, 2:6], want, rtol=1e-6)
    assert out.shape == (8, 8, 3) and np.all(out[0] == 1.0) and np.all(out[:, :2] == 1.0)
    assert blend_details([None, None], [0.5, 0.5], size=size, box=box) is None


def test_the_ratio_of_a_frame_is_what_albedo_and_shading_do_not_explain():
    rng = np.random.default_rng(0)
    s = 6
    nrm = np.zeros((s, s, 3), np.float32)
    nrm[..., 2] = -1.0
    albedo = rng.uniform(0.3, 0.8, (s, s, 3)).astype(np.float32)
    sh = np.zeros((9, 3), np.float32)
    sh[0] = 1 / 0.28209479
    truth = rng.uniform(0.7, 1.3, (s, s, 3)).astype(np.float32)
    tex = albedo * (sh_basis(nrm) @ sh) * truth
    valid = np.ones((s, s), bool)
    valid[0, 0] = False
    d = detail_ratio(tex, valid, albedo, nrm, sh)
    np.testing.assert_allclose(d[valid], truth[valid], rtol=1e-5)
    assert np.all(d[0, 0] == 1.0)
