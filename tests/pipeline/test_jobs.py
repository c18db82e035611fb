"""Analysis and export in a child process: progress arrives, cancel stops the child quickly."""

from __future__ import annotations

import threading

import pytest

from vdub_studio.core.errors import Cancelled, VdubError
from vdub_studio.core.progress import Progress
from vdub_studio.pipeline.jobs import ExportRequest, run_in_process


@pytest.mark.integration
def test_cancel_stops_the_child(testdata, tmp_path):
    from vdub_studio.core.project import Project

    v = testdata / "video"
    proj = Project.create(tmp_path / "p.vdub", v / "grid_bbaf2n.mpg", v / "grid_pwij3p.mpg")
    seen = []
    prog = Progress(lambda f, m: seen.append((f, m)))

    def cancel_on_first_progress(f, m):
        seen.append((f, m))
        prog.cancel()

    prog.callback = cancel_on_first_progress
    with pytest.raises(Cancelled):
        run_in_process("analyse", proj.folder, proj.snapshot(), prog, unsaved=False)
    assert seen, "no progress came back from the child"
    assert not (proj.folder / "autosave.json").exists()   # a clean project is not autosaved
    assert not [t for t in threading.enumerate() if t.name.startswith("QueueFeeder")]


@pytest.mark.integration
def test_child_errors_become_vdub_errors(testdata, tmp_path):
    from vdub_studio.core.project import Project

    v = testdata / "video"
    proj = Project.create(tmp_path / "p.vdub", v / "grid_bbaf2n.mpg", v / "grid_pwij3p.mpg")
    with pytest.raises(VdubError):
        run_in_process("export", proj.folder, proj.snapshot(), Progress(), unsaved=True,
                       request=ExportRequest(str(tmp_path / "missing_dir" / "x" / "out.mp4"), "nonsense-format"))
    assert (proj.folder / "autosave.json").exists()        # unsaved edits reach the child this way


@pytest.mark.integration
@pytest.mark.slow
def test_the_child_hands_its_results_to_the_editor_session(testdata, tmp_path, stage_calls):
    """The editor's session adopts the child's analysis: the parent runs no stage at all, not even the appearance."""
    from vdub_studio.core.commands import ReplaceEventsCommand, suppressed_spans
    from vdub_studio.core.project import Project
    from vdub_studio.pipeline.motion import merge_with_edits
    from vdub_studio.pipeline.session import Session

    v = testdata / "video"
    proj = Project.create(tmp_path / "p.vdub", v / "grid_bbaf2n.mpg", v / "grid_pwij3p.mpg",
                          script="place white in j three please")
    session = Session(proj)
    try:
        key = session.motion_key()
        handoff = run_in_process("analyse", proj.folder, proj.snapshot(), Progress(), unsaved=False)
        assert handoff.state.has("appearance") and handoff.state.target_track is not None
        for arrays in proj.arrays_dir.glob("*.npz"):
            arrays.unlink()             # the tracks come with the results, not from the disk
        detected = session.adopt_analysis(handoff, key)
        assert detected and session.analysed and session.summary["events_by_kind"]
        assert "analysis" not in session.project.extra                  # the summary is not in the document
        merged = merge_with_edits([], list(detected), suppressed_spans(session.project))
        session.apply(ReplaceEventsCommand(merged))
        session.composite_frame(30)
        assert stage_calls == []
        assert session.renderer().motion.events == merged
    finally:
        session.close()


@pytest.mark.integration
def test_the_export_child_burns_in_the_timecode_when_asked(testdata, tmp_path):
    import cv2
    import numpy as np

    from vdub_studio.core.project import Project
    from vdub_studio.pipeline.burnin import band_rows

    v = testdata / "video"
    proj = Project.create(tmp_path / "p.vdub", v / "grid_bbaf2n.mpg", v / "grid_pwij3p.mpg")
    for name, burn in (("burnt", True), ("plain", False)):
        n = run_in_process("export", proj.folder, proj.snapshot(), Progress(), unsaved=False,
                           request=ExportRequest(str(tmp_path / name), "png", (0, 2), burn_in=burn))
        assert n == 2
    burnt, plain = (cv2.imread(str(tmp_path / k / "frame_000001.png")) for k in ("burnt", "plain"))
    y0, _ = band_rows(plain.shape[0])
    assert np.array_equal(burnt[:y0], plain[:y0]) and (burnt[y0:] != plain[y0:]).any(axis=2).sum() > 100
