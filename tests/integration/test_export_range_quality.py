"""An export of the in-out range at a chosen quality writes those frames, and a lower quality a smaller file."""

from __future__ import annotations

import pytest

from tests.conftest import require


@pytest.mark.integration
def test_range_and_crf_reach_the_encoder(testdata, tmp_path):
    from vdub_studio.core.project import Project
    from vdub_studio.media import probe
    from vdub_studio.pipeline.session import Session

    video = testdata / "video"
    target, dubber = require(video / "grid_bbaf2n.mpg"), require(video / "grid_pwij3p.mpg")
    session = Session(Project.create(tmp_path / "grid.vdub", target, dubber))
    try:
        sizes = {}
        for crf in (18, 30):
            out = tmp_path / f"cut_{crf}.mp4"
            assert session.export(out, "mp4", frame_range=(10, 30), crf=crf) == 20
            assert probe(out).timebase.n_frames == 20
            sizes[crf] = out.stat().st_size
        assert sizes[30] < sizes[18] * 0.8
    finally:
        session.close()
