"""An editor's session on the GRID project with the real pipeline Session (issue 5's acceptance path)."""

from __future__ import annotations

import numpy as np
import pytest
from PySide6.QtCore import QThreadPool

from vdub_studio.core.events import EventKind, LipEvent
from vdub_studio.gui.main_window import MainWindow
from vdub_studio.gui.settings import AppSettings

from helpers import drag, view_point


@pytest.fixture
def grid_window(qtbot, testdata, tmp_path):
    from vdub_studio.core.project import Project

    v = testdata / "video"
    proj = Project.create(tmp_path / "grid.vdub", v / "grid_bbaf2n.mpg", v / "grid_pwij3p.mpg",
                          script="place white in j three please")
    proj.events = [LipEvent(0.44, 0.52, EventKind.BILABIAL, id="p1"), LipEvent(1.68, 1.76, id="p2")]
    proj.save()
    win = MainWindow(AppSettings(organisation="VDubTest", application="grid-tests", audio_enabled=False),
                     synchronous=True)
    win.confirm_discard = lambda: True
    qtbot.addWidget(win)
    win.resize(1400, 900)
    win.show()
    qtbot.waitExposed(win)
    assert win.open_project(proj.folder, recover=False), win.errors
    qtbot.wait(50)
    yield win
    win.close()
    QThreadPool.globalInstance().waitForDone(10000)


@pytest.mark.integration
def test_edit_grid_project_and_export(qtbot, grid_window, tmp_path):
    win = grid_window
    session = win.session
    tl = win.timeline
    win.model.set_frame(13)                                  # 0.52-0.56 s: just after the closure
    first = win.review.last
    assert first is not None and first.frame == 13 and first.composite.shape == (288, 360, 3)
    rev = session.revision
    g, plot = tl.graphics, tl.plots["events"]
    drag(g, view_point(g, plot, 0.52, 0.5), view_point(g, plot, 0.575, 0.5))
    ev = session.project.events[0]
    assert ev.end == pytest.approx(0.56) and win.controller.stack.count() == 1      # snapped, one step
    assert session.revision > rev                                                   # previews dropped
    assert win.review.last.frame == 13 and win.review.last.request_id > first.request_id  # re-rendered
    assert win.isWindowModified()
    win.undo_action.trigger()
    assert session.project.events[0].end == pytest.approx(0.52)
    assert win.review.last.frame == 13 and np.array_equal(win.review.last.composite, first.composite)
    # (the analysed shot's undo is checked bit for bit in test_analysis_fills_curves_alignment_and_meshes)
    # add and delete an event, change a gain
    tl.event_add_requested.emit(2.4, 2.48)
    assert len(session.project.events) == 3
    added = [e for e in session.project.events if e.start == pytest.approx(2.4)][0]
    tl.event_delete_requested.emit(added.id)
    assert len(session.project.events) == 2
    win.curves.gain.setValue(1.4)
    assert session.project.gain_map()["jawOpen"] == 1.4
    # export through the job system: a playable file
    out = tmp_path / "dub.mp4"
    job = win.start_export(out, "mp4")
    qtbot.waitUntil(lambda: job.state != "running", timeout=300000)
    assert job.state == "done", job.error
    from vdub_studio.media import probe

    info = probe(out)
    assert info.timebase.n_frames == session.timebase.n_frames
    assert info.audio, "the export has no audio stream"


@pytest.mark.integration
@pytest.mark.slow
def test_analysis_fills_curves_alignment_and_meshes(qtbot, grid_window, tmp_path):
    win = grid_window
    job = win.analyse()
    qtbot.waitUntil(lambda: job.state != "running", timeout=600000)
    assert job.state == "done", job.error
    qtbot.waitUntil(lambda: win.curves.tables is not None and win.curves.tables.raw is not None, timeout=120000)
    x, y = win.curves.lines["final"].getData()
    assert x is not None and len(x) == win.session.timebase.n_frames
    win.docks["Curves"].raise_()                               # tabbed behind the timeline
    qtbot.waitUntil(lambda: win.curves.isVisible(), timeout=5000)
    assert win.curves.index_plot.isVisible()                   # i(t) is shown once analysed
    win.docks["Timeline"].raise_()
    qtbot.waitUntil(lambda: win.timeline.isVisible(), timeout=5000)
    qtbot.wait(50)
    # on the analysed shot: drag a closure's end later, one undo step, the preview changes; undo restores it
    session, tl = win.session, win.timeline
    ev = min((e for e in session.project.events if e.kind is EventKind.BILABIAL), key=lambda e: e.start)
    fps = float(session.timebase.fps)
    frame = int(np.ceil(ev.end * fps - 1e-6))                   # the first frame that starts after the closure
    win.model.set_frame(frame)
    qtbot.waitUntil(lambda: win.review.last is not None and win.review.last.frame == frame, timeout=60000)
    before = win.review.last
    original = before.composite.copy()
    steps = win.controller.stack.count()
    g, plot = tl.graphics, tl.plots["events"]
    drag(g, view_point(g, plot, ev.end, 0.5), view_point(g, plot, ev.end + 0.075, 0.5))
    assert win.controller.stack.count() == steps + 1
    end = session.document.event(ev.id).end
    assert end >= (frame + 1) / fps - 1e-6 and end * fps == pytest.approx(round(end * fps))  # snapped, later
    qtbot.waitUntil(lambda: win.review.last.request_id > before.request_id, timeout=60000)
    edited = win.review.last
    assert edited.frame == frame and not np.array_equal(edited.composite, original)  # now closed
    win.undo_action.trigger()
    assert session.document.event(ev.id).end == pytest.approx(ev.end)
    qtbot.waitUntil(lambda: win.review.last.request_id > edited.request_id, timeout=60000)
    assert win.review.last.frame == frame
    assert np.array_equal(win.review.last.composite, original)                     # bit-identical
    labels = [w[2] for w in win.timeline.words]
    assert "please" in labels                                   # the dub's words, on the target clock
    assert win.mesh_view.geometry is not None and win.mesh_view.geometry.shape[1:] == (468, 3)
    assert [c for c in win.preflight.checks if c.name == "target: faces seen"][0].value == "1"
    # the quality figures of the current composite, computed as a job
    assert win.metrics.button.isEnabled()
    job = win.compute_metrics()
    qtbot.waitUntil(lambda: job.state != "running", timeout=600000)
    assert job.state == "done", job.error
    names = [win.metrics.table.item(i, 0).text() for i in range(win.metrics.table.rowCount())]
    assert "Closures that close" in names and "Picture untouched outside the mouth" in names
    assert win.metrics.verdicts["outside_mask_identical"] == "pass"
    # every export format is offered once analysed; a data export and the review render run as jobs
    from vdub_studio.gui.export_dialog import FORMATS, ExportDialog
    from vdub_studio.media import probe

    dlg = ExportDialog(tmp_path, "grid", win, available=win.export_formats())
    qtbot.addWidget(dlg)
    assert all(dlg.format.model().item(i).isEnabled() for i in range(len(FORMATS)))
    dlg.select("livelink_csv")
    out, fmt = dlg.chosen()
    assert out == tmp_path / "grid_livelink.csv"
    job = win.start_export(out, fmt)
    qtbot.waitUntil(lambda: job.state != "running", timeout=120000)
    assert job.state == "done", job.error
    lines = out.read_text().splitlines()
    assert lines[0].startswith("Timecode") and "JawOpen" in lines[0]
    assert len(lines) == 1 + win.session.timebase.n_frames
    dlg.select("review")
    out, fmt = dlg.chosen()
    job = win.start_export(out, fmt)
    qtbot.waitUntil(lambda: job.state != "running", timeout=600000)
    assert job.state == "done", job.error
    info = probe(out)
    assert info.timebase.n_frames == win.session.timebase.n_frames
    assert info.width > 2 * win.session.target_info.width      # original | dubber | result
