"""The main window as an editor uses it, on a real project folder with an in-memory session."""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest
from PySide6.QtCore import QThreadPool, Qt

from vdub_studio.core.project import Project
from vdub_studio.gui.main_window import MainWindow
from vdub_studio.core.performance import head_angles
from vdub_studio.pipeline.preflight import preflight_checks
from vdub_studio.gui.settings import AppSettings

from conftest import FakeSession
from helpers import click, drag, view_point


@pytest.fixture
def project_dir(tmp_path):
    (tmp_path / "target.mp4").write_bytes(b"target")
    (tmp_path / "dubber.mp4").write_bytes(b"dubber")
    folder = tmp_path / "shot.vdub"
    proj = Project.create(folder, tmp_path / "target.mp4", tmp_path / "dubber.mp4", script="bin blue")
    from vdub_studio.core.events import EventKind, LipEvent

    proj.events = [LipEvent(0.6, 0.8, id="a"), LipEvent(1.6, 1.8, id="b", kind=EventKind.LABIODENTAL)]
    proj.save()
    return folder


@pytest.fixture
def window(qtbot, project_dir):
    sessions = []

    def factory(project):
        sessions.append(FakeSession(project))
        return sessions[-1]

    win = MainWindow(AppSettings(organisation="VDubTest", application="gui-tests", audio_enabled=False, jobs_in_process=False),
                     session_factory=factory, synchronous=True)
    win.confirm_discard = lambda: True
    win.sessions = sessions
    qtbot.addWidget(win)
    win.show()
    qtbot.waitExposed(win)
    assert win.open_project(project_dir, recover=False)
    return win


def test_drag_boundary_updates_preview_and_dirty_flag(qtbot, window):
    win = window
    session = win.sessions[-1]
    assert win.windowTitle().startswith("shot[*]") and not win.isWindowModified()
    win.model.set_frame(21)
    before = win.review.last.composite.copy()
    tl = win.timeline
    g, plot = tl.graphics, tl.plots["events"]
    drag(g, view_point(g, plot, 0.8, 0.5), view_point(g, plot, 0.88, 0.5))
    assert session.project.events[0].end == pytest.approx(0.88)
    assert win.controller.stack.count() == 1 and win.isWindowModified()
    assert (win.review.last.composite[20:30, 20:44] == 0).all()   # frame 21 re-rendered, now closed
    assert 21 in session.invalidated[-1]
    win.undo_action.trigger()
    assert session.project.events[0].end == pytest.approx(0.8)
    assert np.array_equal(win.review.last.composite, before)
    assert not win.isWindowModified()


def test_save_autosave_and_recovery(qtbot, window, project_dir):
    win = window
    win.timeline.event_delete_requested.emit("b")
    assert win.dirty and win.autosave()
    assert (project_dir / "autosave.json").is_file()
    # reopen as after a crash: the recovery prompt restores the autosave
    asked = []
    win.ask_recover = lambda p: asked.append(p.name) or True
    assert win.open_project(project_dir)
    assert asked == ["shot"] and [e.id for e in win.session.project.events] == ["a"]
    assert win.isWindowModified()
    assert win.save() and not win.isWindowModified()
    saved = json.loads((project_dir / "project.json").read_text())
    assert [e["id"] for e in saved["events"]] == ["a"] and not (project_dir / "autosave.json").exists()
    assert win.settings.recent_projects[0].endswith("shot.vdub")
    assert win.recent_menu.actions()


def test_save_as_and_errors(qtbot, window, tmp_path):
    win = window
    assert win.save_as(tmp_path / "copy.vdub")
    assert win.session.project.folder == tmp_path / "copy.vdub" and (tmp_path / "copy.vdub" / "project.json").is_file()
    assert not win.open_project(tmp_path / "nothing.vdub")
    assert "not a VDub Studio project" in win.errors[-1]


def test_layout_is_remembered(qtbot, project_dir):
    s = AppSettings(organisation="VDubTest", application="gui-tests", jobs_in_process=False)
    a = MainWindow(s, session_factory=FakeSession, synchronous=True)
    qtbot.addWidget(a)
    a.show()
    qtbot.waitUntil(lambda: a.docks["Jobs"].isVisible() or not a.docks["Jobs"].isHidden())
    assert not a.docks["Curves"].isHidden()      # the first-run layout shows every panel
    a.docks["Curves"].hide()
    a.close()
    assert s.window_state
    b = MainWindow(s, session_factory=FakeSession, synchronous=True)
    qtbot.addWidget(b)
    b.show()
    assert b.docks["Curves"].isHidden() and not b.docks["Timeline"].isHidden()


def test_analysis_job_can_be_cancelled_and_export_runs(qtbot, window, tmp_path):
    win = window
    session = win.sessions[-1]
    job = win.analyse()
    qtbot.waitUntil(lambda: job.fraction > 0, timeout=5000)
    job.cancel()
    qtbot.waitUntil(lambda: job.state != "running", timeout=5000)
    assert job.state == "cancelled" and session.analyse_calls == 0
    row = win.jobs.rows[-1]
    assert not row.cancel_button.isEnabled()
    out = tmp_path / "out.mp4"
    job = win.start_export(out, "mp4")
    qtbot.waitUntil(lambda: job.state != "running", timeout=5000)
    assert job.state == "done" and out.read_bytes() == b"ok" and session.exported == [(out, "mp4")]
    QThreadPool.globalInstance().waitForDone(5000)


def test_textgrid_export_import_is_one_undo_step(qtbot, window, tmp_path):
    win = window
    tg = tmp_path / "ev.TextGrid"
    job = win.start_export(tg, "textgrid")
    qtbot.waitUntil(lambda: job.state != "running", timeout=5000)
    assert job.state == "done", job.error
    win.timeline.event_delete_requested.emit("a")
    assert len(win.session.project.events) == 1
    count = win.controller.stack.count()
    assert win.import_textgrid(tg)
    assert win.controller.stack.count() == count + 1
    assert sorted((round(e.start, 3), round(e.end, 3)) for e in win.session.project.events) == [(0.6, 0.8), (1.6, 1.8)]
    assert [w[2] if isinstance(w, tuple) else w.label for w in win.timeline.words] == ["bin", "blue"]
    win.controller.stack.undo()
    assert len(win.session.project.events) == 1


def test_inspector_and_curves_edit_through_commands(qtbot, window):
    win = window
    doc = win.controller.doc
    w = win.inspector.widgets["w_f"]
    w.setValue(500.0)
    assert doc.project.params.w_f == 500.0
    assert "jumping between distant actor frames" in w.toolTip()
    box = win.inspector.widgets["length_policy"]
    box.setCurrentIndex(box.findData("trim"))
    assert doc.project.params.length_policy == "trim"
    win.inspector.widgets["dubber_offset_s"].auto.setChecked(False)
    assert doc.project.params.dubber_offset_s == 0.0
    curves = win.curves
    curves.names.setCurrentItem(curves.names.findItems("jawOpen", Qt.MatchFlag.MatchExactly)[0])
    curves.gain.setValue(1.5)
    curves.gain.setValue(1.6)
    assert doc.gains == {"jawOpen": 1.6}
    n = win.controller.stack.count()
    curves.expressiveness.setValue(1.2)
    assert doc.project.params.expressiveness == 1.2 and win.controller.stack.count() == n + 1
    assert len(curves.lines["final"].getData()[0]) == 75
    win.docks["Curves"].raise_()
    qtbot.waitUntil(lambda: curves.isVisible() and curves.graphics.width() > 100)
    qtbot.wait(20)
    g = curves.graphics
    click(g, view_point(g, curves.plot, 1.01, 0.5), double=True)   # inside frame 25 (pixels round)
    assert doc.project.curve_overrides and doc.project.curve_overrides[0].keys[0][0] == 25
    assert len(curves.key_items) == 1
    key = curves.key_items[0]
    drag(g, view_point(g, curves.plot, 1.0, float(key.pos().y())), view_point(g, curves.plot, 1.0, 0.9))
    assert doc.project.curve_overrides[0].keys[0][1] == pytest.approx(0.9, abs=0.03)
    win.controller.stack.undo()
    win.controller.stack.undo()
    assert doc.project.curve_overrides == ()


def test_number_fields_step_in_their_unit_and_commit_once(qtbot, window):
    """Arrow steps fit each parameter; a typed value is one edit; a burst of steps is one undo step."""
    from PySide6.QtWidgets import QAbstractSpinBox

    win = window
    insp, stack = win.inspector, win.controller.stack
    steps = {name: insp.widgets[name].singleStep() for name in
             ("w_b", "w_m", "w_f", "expressiveness", "extrapolation", "feather_radius", "interpolation",
              "closure_window", "detail_window")}
    assert steps == {"w_b": 0.1, "w_m": 1.0, "w_f": 50.0, "expressiveness": 0.05, "extrapolation": 0.05,
                     "feather_radius": 0.5, "interpolation": 0.05, "closure_window": 1, "detail_window": 1}
    spins = [w for w in insp.widgets.values() if isinstance(w, QAbstractSpinBox)]
    spins += [insp.widgets["dubber_offset_s"].spin, win.curves.gain, win.curves.expressiveness]
    assert spins and not any(w.keyboardTracking() for w in spins)
    now = [100.0]
    insp.gestures.clock = lambda: now[0]
    w = insp.widgets["w_m"]
    w.selectAll()
    n = stack.count()
    qtbot.keyClicks(w, "25")
    assert win.controller.doc.project.params.w_m == 10.0 and stack.count() == n   # not yet committed
    qtbot.keyClick(w, Qt.Key.Key_Return)
    assert win.controller.doc.project.params.w_m == 25.0 and stack.count() == n + 1
    for _ in range(3):             # three quick arrow steps: one undo step
        w.stepBy(1)
        now[0] += 0.2
    assert win.controller.doc.project.params.w_m == 28.0 and stack.count() == n + 2
    now[0] += 5.0                  # after a pause: a new step
    w.stepBy(1)
    assert stack.count() == n + 3
    stack.undo()
    stack.undo()
    assert win.controller.doc.project.params.w_m == 25.0


def test_review_modes_and_transport_keys(qtbot, window):
    win = window
    win.layout_actions["difference"].trigger()
    assert win.review.mode == "difference"
    win.layout_actions["side_by_side"].trigger()
    assert win.review.panels["target"].isVisible()
    win.model.set_frame(5)
    win.transport.step(10)
    assert win.model.frame == 15
    assert "frame 15" in win.frame_label.text() and "silent" in win.audio_label.text()


def test_redo_answers_both_shortcuts(qtbot, window):
    from PySide6.QtGui import QKeySequence

    win = window
    redo = win.redo_action
    assert {k.toString() for k in redo.shortcuts()} == {"Ctrl+Shift+Z", "Ctrl+Y"}
    doc = win.controller.doc
    win.inspector.widgets["w_f"].setValue(500.0)
    for keys in ("Ctrl+Y", "Ctrl+Shift+Z"):
        win.controller.stack.undo()
        assert doc.project.params.w_f == 1000.0
        combo = QKeySequence(keys)[0]
        win.activateWindow()
        qtbot.keyClick(win, combo.key(), combo.keyboardModifiers())
        assert doc.project.params.w_f == 500.0, keys


def test_preflight_checks():
    n = 10
    rot = np.repeat(np.eye(3)[None], n, axis=0)
    c, s = np.cos(np.radians(50)), np.sin(np.radians(50))
    rot[3] = [[c, 0, s], [0, 1, 0], [-s, 0, c]]
    yaw, pitch, _ = np.degrees(head_angles(rot)).T
    assert yaw[3] == pytest.approx(50, abs=0.5) and abs(pitch).max() < 1e-6
    lm = np.zeros((n, 478, 3), np.float32)
    lm[:, 291, 0] = 60.0
    valid = np.ones(n, bool)
    valid[7:] = False
    lm[:, :468] += [300.0, 200.0, 0.0]   # inside the 640 x 480 frame, away from its edges
    tr = SimpleNamespace(n_frames=n, face_count=np.array([1] * 9 + [2]), valid=valid, rotation=rot, landmarks=lm,
                         width=640, height=480)
    rows = {c.name: c for c in preflight_checks(target=tr, target_fps=25.0, dubber_fps=30.0, target_s=3.0, dubber_s=4.0)}
    assert rows["target: yaw range"].level == "warn"
    assert rows["target: head turn"].value.startswith("1 frames beyond 42 deg yaw") and rows["target: head turn"].level == "warn"
    assert rows["target: frames without a face"].value == "3 of 10"
    assert rows["target: faces seen"].level == "warn"
    assert rows["target: mouth width"].value == "60 px"
    assert rows["target: face at the frame edge"].level == "ok"
    assert rows["target: mouth covered"].value == "not checked yet (the first render checks it)"
    share = np.zeros(n)
    share[2:4] = 0.2
    covered = {c.name: c for c in preflight_checks(target=tr, occlusion=SimpleNamespace(share=share))}
    assert covered["target: mouth covered"].value.startswith("2 frames")
    assert covered["target: mouth covered"].level == "warn"
    spk = {c.name: c for c in preflight_checks(target=tr, speakers={"target": {"face": 1, "scores": [0.05, 0.43]}})}
    assert spk["target: speaking face"].value.startswith("face 2 from the left") and spk["target: speaking face"].level == "ok"
    close = {c.name: c for c in preflight_checks(target=tr, speakers={"target": {"face": 0, "scores": [0.3, 0.25]}})}
    assert close["target: speaking face"].level == "warn"
    assert rows["length mismatch"].value == "+1.00 s" and rows["length mismatch"].level == "warn"
    assert rows["dubber fps"].level == "warn" and rows["dubber: face track"].value == "not analysed yet"


def test_window_shortcuts_drive_the_transport(qtbot, window):
    win = window
    win.model.set_frame(5)
    win.review.setFocus()
    qtbot.keyClick(win, Qt.Key.Key_Right)
    assert win.model.frame == 6
    qtbot.keyClick(win, Qt.Key.Key_Right, Qt.KeyboardModifier.ShiftModifier)
    assert win.model.frame == 16
    qtbot.keyClick(win, Qt.Key.Key_Left)
    assert win.model.frame == 15
    qtbot.keyClick(win, Qt.Key.Key_Space)
    assert win.transport.playing
    qtbot.keyClick(win, Qt.Key.Key_Space)
    assert not win.transport.playing


def test_wheel_zooms_the_timeline(qtbot, window):
    from PySide6.QtCore import QPoint, QPointF
    from PySide6.QtGui import QWheelEvent
    from PySide6.QtWidgets import QApplication

    win = window
    tl = win.timeline
    g, plot = tl.graphics, tl.plots["events"]
    before = win.model.window
    pos = view_point(g, plot, 1.0, 0.5)
    vp = g.viewport()
    ev = QWheelEvent(pos, QPointF(vp.mapToGlobal(QPoint(int(pos.x()), int(pos.y())))), QPoint(0, 0), QPoint(0, 240),
                     Qt.MouseButton.NoButton, Qt.KeyboardModifier.NoModifier, Qt.ScrollPhase.NoScrollPhase, False)
    QApplication.sendEvent(vp, ev)
    a, b = win.model.window
    assert b - a < (before[1] - before[0]) * 0.9 and a <= 1.0 <= b
    assert tl.plots["words"].getViewBox().viewRange()[0] == pytest.approx([a, b], abs=1e-6)
    # Shift+wheel scrolls without zooming
    ev = QWheelEvent(pos, QPointF(vp.mapToGlobal(QPoint(int(pos.x()), int(pos.y())))), QPoint(0, 0), QPoint(0, -120),
                     Qt.MouseButton.NoButton, Qt.KeyboardModifier.ShiftModifier, Qt.ScrollPhase.NoScrollPhase, False)
    QApplication.sendEvent(vp, ev)
    a2, b2 = win.model.window
    assert a2 > a and b2 - a2 == pytest.approx(b - a, rel=1e-6)


def test_mesh_view_and_metrics_panel(qtbot, window):
    from vdub_studio.gui.mesh_view import mesh_edges, project

    tri = np.array([[0, 1, 2], [1, 2, 3]])
    assert mesh_edges(tri).tolist() == [[0, 1], [0, 2], [1, 2], [1, 3], [2, 3]]
    v = np.array([[1.0, 2.0, 0.0]])
    assert project(v, 90.0)[0] == pytest.approx([0.0, 2.0], abs=1e-9)
    win = window
    session = win.sessions[-1]
    n = 75
    canon = np.random.default_rng(0).normal(size=(n, 468, 3)).astype(np.float32)
    # metrics: not offered before the analysis
    assert not session.analysed and not win.metrics.button.isEnabled()
    session.target_track = SimpleNamespace(n_frames=n, valid=np.ones(n, bool), canonical=canon)
    view = win.mesh_view
    if view.edges is None:
        view.edges = mesh_edges(np.array([[0, 1, 2], [2, 3, 4]]))
    view.set_geometry(canon * 1.1)            # what the motion view brings
    win.model.set_frame(3)
    x, _ = view.wires["captured"].getData()
    assert x is not None and len(x) == 2 * len(view.edges)
    xs, _ = view.wires["synthesised"].getData()
    assert xs is not None and len(xs) == len(x) and view.status.text() == ""
    session.figures = {"closure_hit_rate": 0.9, "psnr_db": 31.5}
    job = win.compute_metrics()
    qtbot.waitUntil(lambda: job.state != "running", timeout=5000)
    assert win.metrics.table.rowCount() == 2 and win.metrics.table.item(0, 0).text() == "Closures that close"
    assert win.metrics.verdicts == {"closure_hit_rate": "pass"}


def test_dub_sits_on_the_target_timeline_at_the_dubber_offset(qtbot, window):
    win = window
    n0 = len(win.timeline.audio)
    words0 = [w[0] for w in win.timeline.words]
    win.inspector.widgets["dubber_offset_s"].auto.setChecked(False)
    win.inspector.widgets["dubber_offset_s"].spin.setValue(0.5)
    assert win.session.project.params.dubber_offset_s == 0.5
    assert len(win.timeline.audio) == n0 + 8000                       # 0.5 s of silence at 16 kHz first
    assert [w[0] for w in win.timeline.words] == pytest.approx([t + 0.5 for t in words0])
    win.controller.stack.undo()
    assert len(win.timeline.audio) == n0


def test_export_dialog_offers_what_the_session_can_write(qtbot, tmp_path):
    from vdub_studio.gui.export_dialog import FORMATS, ExportDialog

    dlg = ExportDialog(tmp_path, "shot", available={"mp4", "png", "textgrid"})
    qtbot.addWidget(dlg)
    enabled = {fid for i, (fid, _, _) in enumerate(FORMATS) if dlg.format.model().item(i).isEnabled()}
    assert enabled == {"mp4", "png", "textgrid"}
    dlg.select("png")
    assert dlg.chosen() == (tmp_path / "shot_frames", "png")
    dlg.select("mp4", tmp_path / "x.mp4")
    assert dlg.chosen() == (tmp_path / "x.mp4", "mp4")


def test_export_dialog_never_suggests_the_clip_and_asks_before_replacing(qtbot, tmp_path):
    """clip.mp4 -> project clip.vdub: the suggestion is clip_dub.mp4, and replacing a file is asked."""
    from vdub_studio.gui.export_dialog import ExportDialog

    (tmp_path / "clip.mp4").write_bytes(b"the actor")
    dlg = ExportDialog(tmp_path, "clip")
    qtbot.addWidget(dlg)
    suggested = {}
    for fmt in ("mp4", "prores", "review", "png"):
        dlg.select(fmt)
        suggested[fmt] = dlg.chosen()[0]
    assert suggested == {"mp4": tmp_path / "clip_dub.mp4", "prores": tmp_path / "clip_dub.mov",
                         "review": tmp_path / "clip_review.mp4", "png": tmp_path / "clip_frames"}
    asked = []
    dlg.confirm_overwrite = lambda path: asked.append(path) or False
    dlg.select("mp4", tmp_path / "clip.mp4")
    dlg.show()
    dlg.accept()
    assert asked == [tmp_path / "clip.mp4"] and dlg.result() != dlg.DialogCode.Accepted and dlg.isVisible()
    dlg.confirm_overwrite = lambda path: asked.append(path) or True
    dlg.accept()
    assert len(asked) == 2 and dlg.result() == dlg.DialogCode.Accepted
    dlg2 = ExportDialog(tmp_path, "clip")  # a new file is not asked about
    qtbot.addWidget(dlg2)
    dlg2.confirm_overwrite = lambda path: pytest.fail("asked about a new file")
    dlg2.accept()
    assert dlg2.result() == dlg2.DialogCode.Accepted


def test_asynchronous_window_edit_and_preview(qtbot, project_dir):
    """The real configuration: edits and previews on workers, the GUI thread never waits for them."""
    win = MainWindow(AppSettings(organisation="VDubTest", application="gui-tests", audio_enabled=False,
                                 jobs_in_process=False), session_factory=FakeSession, synchronous=False)
    win.confirm_discard = lambda: True
    qtbot.addWidget(win)
    win.show()
    qtbot.waitExposed(win)
    assert win.open_project(project_dir, recover=False)
    win.model.set_frame(21)
    qtbot.waitUntil(lambda: win.review.last is not None and win.review.last.frame == 21, timeout=5000)
    before = win.review.last.request_id
    tl = win.timeline
    g, plot = tl.graphics, tl.plots["events"]
    drag(g, view_point(g, plot, 0.8, 0.5), view_point(g, plot, 0.88, 0.5))
    qtbot.waitUntil(lambda: win.controller.stack.count() == 1, timeout=5000)
    qtbot.waitUntil(lambda: win.review.last.request_id > before and (win.review.last.composite[20:30, 20:44] == 0).all(),
                    timeout=5000)
    assert win.session.project.events[0].end == pytest.approx(0.88)
    assert win.isWindowModified()
    win.undo_action.trigger()
    win.controller.wait()
    assert win.session.project.events[0].end == pytest.approx(0.8)
    qtbot.waitUntil(lambda: (win.review.last.composite[20:30, 20:44] != 0).any(), timeout=5000)
    assert win.save() and not win.isWindowModified()
    win.preview.wait()


def test_moved_media_is_relinked_on_open(qtbot, window, project_dir, tmp_path):
    win = window
    moved = tmp_path / "moved_target.mp4"
    (tmp_path / "target.mp4").rename(moved)
    asked = []
    win.ask_relink = lambda role, problem: asked.append((role, problem)) or moved
    assert win.open_project(project_dir, recover=False)
    assert asked and asked[0][0] == "target" and "missing" in asked[0][1]
    assert Project.load(project_dir).target_path() == moved.resolve()
    # giving up leaves a clear message
    moved.rename(tmp_path / "gone.mp4")
    win.ask_relink = lambda role, problem: None
    assert not win.open_project(project_dir, recover=False)
    assert "target" in win.errors[-1] and "missing" in win.errors[-1]
