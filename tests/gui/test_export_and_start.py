"""The export dialog (range, quality, finished notice, whole path) and the start page with its disabled transport."""

from __future__ import annotations

from PySide6.QtWidgets import QToolBar

from vdub_studio.gui.export_dialog import ExportDialog
from vdub_studio.gui.main_window import MainWindow
from vdub_studio.gui.settings import AppSettings

from windows import close_window, fake_window, media_project


def test_export_range_quality_and_done_notice(qtbot, tmp_path):
    win = fake_window(qtbot)
    assert win.open_project(media_project(tmp_path, "a.vdub"), recover=False)
    m = win.model
    m.set_frame(10)
    m.set_in()
    m.set_frame(29)
    m.set_out()
    m.set_selection(1.2, 1.6)
    ranges = win.export_ranges()
    assert ranges == {"in_out": (10, 30), "selection": (30, 40)}
    dlg = ExportDialog(tmp_path, "a", win, available=win.export_formats(), ranges=ranges)
    qtbot.addWidget(dlg)
    assert dlg.path.minimumWidth() >= 500
    assert [dlg.range.itemText(i) for i in range(dlg.range.count())] == [
        "Whole shot", "In to out (I/O marks): frames 10-29", "Selected span: frames 30-39"]
    assert dlg.options() == {"frame_range": None, "crf": 18, "burn_in": False}
    assert dlg.select_range("in_out")
    dlg.quality.setCurrentIndex(1)
    assert dlg.options() == {"frame_range": (10, 30), "crf": 23, "burn_in": False}
    dlg.select("prores")
    assert not dlg.quality.isEnabled() and dlg.options() == {"frame_range": (10, 30), "crf": None, "burn_in": False}
    dlg.select("curves_csv")
    assert not dlg.range.isEnabled() and dlg.options() == {"frame_range": None, "crf": None, "burn_in": False}
    dlg.select("mp4", tmp_path / "cut.mp4")
    shown = []
    win.show_in_folder = lambda path: shown.append(path) or True
    job = win.start_export(*dlg.chosen(), **dlg.options())
    qtbot.waitUntil(lambda: job.state != "running", timeout=5000)
    assert job.state == "done"
    assert win.session.export_options == {"frame_range": (10, 30), "crf": 23, "burn_in": False}
    box = win.export_notice
    assert box.isVisible() and box.text() == "Done: cut.mp4" and str(tmp_path / "cut.mp4") in box.informativeText()
    show = next(b for b in box.buttons() if b.text() == "Show in folder")
    show.click()
    assert shown == [tmp_path / "cut.mp4"]
    close_window(win)


def test_start_page_and_disabled_transport(qtbot, tmp_path):
    folder = media_project(tmp_path, "recent.vdub")
    win = fake_window(qtbot)
    win.settings.add_recent(str(folder))
    win._rebuild_recent()
    start = win.placeholder
    assert win.centralWidget() is start
    assert start.new_button.isVisible() and start.open_button.isVisible()
    assert start.recent.count() == 1 and "recent.vdub" in start.recent.item(0).text()
    for act in (win.act_play, win.act_next, win.act_prev, win.act_loop, win.act_play_marked):
        assert not act.isEnabled(), act.text()
    assert all(not a.isEnabled() for a in win.timeline_actions.values())
    asked = []
    win.new_project_dialog = lambda: asked.append("new")
    start.new_button.click()
    assert asked == ["new"]
    start.recent.itemActivated.emit(start.recent.item(0))
    assert win.session is not None and win.session.project.folder == folder
    assert win.act_play.isEnabled() and all(a.isEnabled() for a in win.timeline_actions.values())
    close_window(win)


def test_toolbar_tips_name_the_keys(qtbot):
    win = MainWindow(AppSettings(organisation="VDubTest", application="gui-tests"), synchronous=True)
    qtbot.addWidget(win)
    tb = next(t for t in win.findChildren(QToolBar) if t.objectName() == "toolbar_main")
    tips = {a.text().replace("&", ""): a.toolTip() for a in tb.actions() if not a.isSeparator()}
    assert tips["Play / pause"] == "Play / pause  (Space)"
    assert tips["Open project..."].endswith("(Ctrl+O)")
    assert tips["Loop selection"].endswith("(Ctrl+/)")
    assert all(not a.icon().isNull() for a in (win.act_play, win.act_open, win.act_save))
    win.close()


def test_burn_in_checkbox_reaches_session_export(qtbot, tmp_path):
    win = fake_window(qtbot)
    assert win.open_project(media_project(tmp_path, "b.vdub"), recover=False)
    dlg = ExportDialog(tmp_path, "b", win, available=win.export_formats())
    qtbot.addWidget(dlg)
    assert not dlg.burn_in.isChecked()                 # MP4 master: off by default
    dlg.select("review", tmp_path / "rev.mp4")
    assert dlg.burn_in.isEnabled() and dlg.burn_in.isChecked()   # review: on by default
    job = win.start_export(*dlg.chosen(), **dlg.options())
    qtbot.waitUntil(lambda: job.state != "running", timeout=5000)
    assert job.state == "done" and win.session.exported[-1] == (tmp_path / "rev.mp4", "review")
    assert win.session.export_options["burn_in"] is True
    dlg.select("review", tmp_path / "rev2.mp4")
    dlg.burn_in.setChecked(False)                      # the user turns it off
    job = win.start_export(*dlg.chosen(), **dlg.options())
    qtbot.waitUntil(lambda: job.state != "running", timeout=5000)
    assert job.state == "done" and win.session.export_options["burn_in"] is False
    dlg.select("curves_csv")
    assert not dlg.burn_in.isEnabled() and dlg.options()["burn_in"] is False
    close_window(win)


def test_delivery_formats_are_offered_with_a_range(qtbot, tmp_path):
    from vdub_studio.pipeline.session import Session

    dlg = ExportDialog(tmp_path, "c", None, available=set(Session.VIDEO_FORMATS))
    qtbot.addWidget(dlg)
    for fid, name in (("prores4444", "c_dub.mov"), ("dnxhr", "c_dub.mov"), ("png16", "c_frames16"),
                      ("exr", "c_exr")):
        dlg.select(fid)
        out, fmt = dlg.chosen()
        assert fmt == fid and out == tmp_path / name
        assert dlg.range.isEnabled() and not dlg.quality.isEnabled()
    assert set(Session.VIDEO_FORMATS) <= set(Session.EXPORT_FORMATS)
