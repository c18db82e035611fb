"""The cuts `dub` checks before any work are kept with the project, so analysis does not look for them again."""

from __future__ import annotations

import pytest

from tests.conftest import require


@pytest.mark.integration
def test_recorded_cuts_are_what_the_project_reports_without_decoding(testdata, tmp_path, monkeypatch):
    from vdub_studio.core.project import Project
    from vdub_studio.media.cuts import Cut
    from vdub_studio.pipeline import cuts

    v = testdata / "video"
    proj = Project.create(tmp_path / "p.vdub", require(v / "grid_bbaf2n.mpg"), require(v / "grid_pwij3p.mpg"))
    cuts.record_cuts(proj, "target", [Cut(30, 1.2)])

    def no_decoding(*a, **k):
        raise AssertionError("the clip was decoded again")
    monkeypatch.setattr(cuts, "detect_cuts", no_decoding)
    assert cuts.project_cuts(proj, "target") == [30]
    cuts.record_cuts(proj, "target", [])
    assert cuts.project_cuts(proj, "target", store=False) == []
