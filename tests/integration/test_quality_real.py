"""The quality benchmark's figures on the GRID pair: the composite follows the dub."""

from __future__ import annotations

import pytest

from tests.conftest import require
from vdub_studio.bench.quality import PAIRS, run

pytestmark = pytest.mark.integration


def test_grid_pair_quality(testdata):
    for name in PAIRS["grid"][:2]:
        require(testdata / "video" / name)
    fig = run(testdata=testdata, pairs=("grid",))["grid"]
    assert fig["outside_mask_identical"] is True
    assert fig["region_below_eyes"] is True
    assert fig["retracked_valid_fraction"] >= 0.99
    assert fig["closure_hit_rate"] >= 0.95
    assert fig["open_corr"] >= 0.8 and fig["open_corr"] > fig["open_corr_untouched"] + 0.1
    assert fig["self_reenactment_psnr"] >= 30.0
    assert fig["changed_frames"] > 0


def test_512_pair_self_reenactment_meets_the_aim(testdata):
    # the 512 x 512 pair, without a script: the actor driven by its own performance
    # reproduces the changed region to at least 30 dB (geometric and appearance detail)
    for name in PAIRS["hdtf"][:2]:
        require(testdata / "video" / name)
    fig = run(testdata=testdata, pairs=("hdtf",))["hdtf"]
    assert fig["outside_mask_identical"] is True
    assert fig["region_below_eyes"] is True
    assert fig["self_reenactment_psnr"] >= 30.0
    assert fig["open_corr"] >= 0.8 and fig["open_corr"] > fig["open_corr_untouched"] + 0.1
    assert fig["closure_hit_rate"] > fig["closure_hit_rate_untouched"]
