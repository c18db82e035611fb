"""Compositing: feathering, blending, and bit-identity outside the change region."""

from __future__ import annotations

import numpy as np
import pytest

from vdub_studio.render.composite import change_region, composite, feather_mask


def ellipse_mask(h, w, cx, cy, rx, ry):
    yy, xx = np.mgrid[0:h, 0:w]
    return ((xx - cx) / rx) ** 2 + ((yy - cy) / ry) ** 2 <= 1


def test_feather_ramps_inwards_and_stays_inside_the_mask():
    m = ellipse_mask(60, 80, 40, 30, 25, 15)
    a = feather_mask(m, radius_px=6)
    assert a.dtype == np.float32
    assert np.all(a[~m] == 0)
    assert a[30, 40] == 1.0
    assert 0 < a[30, 16] < 1  # near the left edge
    # monotone along a ray from the edge to the centre
    row = a[30, 15:41]
    assert np.all(np.diff(row) >= 0)
    np.testing.assert_array_equal(feather_mask(m, radius_px=0), m.astype(np.float32))
    # the frame border counts as outside
    edge = np.zeros((10, 10), bool)
    edge[:, :5] = True
    assert feather_mask(edge, radius_px=3)[5, 0] < 0.5


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("color_match", [None, "mean_std", "poisson"])
def test_pixels_outside_the_change_region_are_bit_identical(seed, color_match):
    rng = np.random.default_rng(seed)
    h, w = 72, 96
    original = rng.integers(0, 256, (h, w, 3), dtype=np.uint8)
    keep = original.copy()
    rendered = rng.random((h, w, 3)).astype(np.float32)
    mask = ellipse_mask(h, w, rng.uniform(30, 60), rng.uniform(25, 45), 18, 12)
    alpha = feather_mask(mask, radius_px=rng.uniform(0, 8))
    warp = ellipse_mask(h, w, 48, 60, 30, 10)
    background = rng.integers(0, 256, (h, w, 3), dtype=np.uint8)
    region = change_region(alpha, warp)
    # weights leaking outside the region are ignored too
    leaky = alpha.copy()
    leaky[0:5, 0:5] = 1.0
    out = composite(original, rendered, leaky, change_region=region, background=background,
                    strength=rng.uniform(0.3, 1.0), color_match=color_match)
    np.testing.assert_array_equal(original, keep)  # input untouched
    assert out.dtype == np.uint8 and out.shape == original.shape
    np.testing.assert_array_equal(out[~region], original[~region])
    assert (out[region] != original[region]).any()
    # in the warp support but outside the blend mask, the background shows
    only_warp = region & (alpha == 0)
    np.testing.assert_array_equal(out[only_warp], background[only_warp])


def test_blend_values_and_strength():
    h, w = 40, 40
    original = np.full((h, w, 3), 100, np.uint8)
    rendered = np.full((h, w, 3), 200 / 255.0, np.float32)
    alpha = np.zeros((h, w), np.float32)
    alpha[10:30, 10:30] = 1.0
    alpha[10:30, 10] = 0.25
    region = alpha > 0
    out = composite(original, rendered, alpha, change_region=region)
    assert out[20, 20, 0] == 200 and out[20, 10, 0] == 125
    half = composite(original, rendered, alpha, change_region=region, strength=0.5)
    assert half[20, 20, 0] == 150
    zero = composite(original, rendered, alpha, change_region=region, strength=0.0)
    np.testing.assert_array_equal(zero, original)
    # uint8 rendered input is accepted
    out8 = composite(original, (rendered * 255).round().astype(np.uint8), alpha, change_region=region)
    np.testing.assert_array_equal(out8, out)


def test_mean_std_matching_removes_a_colour_offset_at_the_seam():
    h, w = 60, 60
    rng = np.random.default_rng(1)
    original = np.clip(120 + rng.normal(0, 10, (h, w, 3)), 0, 255).astype(np.uint8)
    rendered = np.clip(original / 255.0 + 0.2, 0, 1).astype(np.float32)  # too bright
    alpha = feather_mask(ellipse_mask(h, w, 30, 30, 20, 20), radius_px=6)
    region = alpha > 0
    plain = composite(original, rendered, alpha, change_region=region)
    matched = composite(original, rendered, alpha, change_region=region, color_match="mean_std")
    err_plain = np.abs(plain[region].astype(float) - original[region]).mean()
    err_matched = np.abs(matched[region].astype(float) - original[region]).mean()
    assert err_matched < 0.3 * err_plain


def test_composite_validates_inputs():
    f = np.zeros((8, 8, 3), np.uint8)
    with pytest.raises(ValueError, match="mask_soft"):
        composite(f, f, np.zeros((4, 4)), change_region=np.zeros((8, 8), bool))
    with pytest.raises(ValueError, match="strength"):
        composite(f, f, np.zeros((8, 8)), change_region=np.zeros((8, 8), bool), strength=2)
    with pytest.raises(ValueError, match="color_match"):
        composite(f, f, np.zeros((8, 8)), change_region=np.zeros((8, 8), bool), color_match="x")
    with pytest.raises(ValueError, match="uint8"):
        composite(f.astype(float), f, np.zeros((8, 8)), change_region=np.zeros((8, 8), bool))


@pytest.mark.parametrize("dtype", [np.uint8, np.float32])
def test_masked_copy_equals_copyto_into_a_view(dtype):
    from vdub_studio.render.composite import masked_copy

    rng = np.random.default_rng(3)
    frame = (rng.random((40, 50, 3)) * 255).astype(dtype)
    src = (rng.random((20, 30, 3)) * 255).astype(dtype)
    mask = rng.random((20, 30)) > 0.4
    want = frame.copy()
    np.copyto(want[5:25, 10:40], src, where=mask[..., None])
    got = frame.copy()
    masked_copy(got[5:25, 10:40], src, mask)  # a view: written in place
    assert np.array_equal(got, want)
    # single-channel images take the NumPy path
    g, want_g = frame[..., 0].copy(), frame[..., 0].copy()
    np.copyto(want_g[5:25, 10:40], src[..., 0], where=mask)
    masked_copy(g[5:25, 10:40], src[..., 0], mask)
    assert np.array_equal(g, want_g)
    with pytest.raises(ValueError, match="masked_copy"):
        masked_copy(got, src, mask)
