"""The delivery benchmark on a short reel: every frame copied, memory flat against the reel's length."""

from __future__ import annotations

import pytest

from tests.conftest import require
from vdub_studio.bench import BENCHMARKS, load


def test_registered():
    assert BENCHMARKS["delivery"] == "vdub_studio.bench.delivery"
    assert callable(load("delivery").run)


@pytest.mark.integration
@pytest.mark.slow
def test_a_short_run_copies_everything_and_its_memory_does_not_grow(testdata):
    from vdub_studio.bench.delivery import PARTS, run

    for name, _, _ in PARTS:
        require(testdata / "video" / name)
    fig = run(testdata=testdata, frames=60, repeats=1, encode=False)
    assert fig["copied_frames"] == 60 and fig["dubbed_shots"] == 1 and fig["copy_ratio"] > 0
    assert set(fig["peak_rss_mb"]) == {"60", "240"} and abs(fig["peak_rss_growth_mb"]) < 8
