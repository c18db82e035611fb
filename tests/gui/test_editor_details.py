"""Details an editor relies on: wipe seam, play state, the jobs list, the new-project form, closing safely."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from vdub_studio.gui.dialogs import NewProjectDialog
from vdub_studio.gui.jobs import JobsPanel

from windows import close_window, fake_window, media_project


@pytest.fixture
def win(qtbot, tmp_path):
    w = fake_window(qtbot)
    assert w.open_project(media_project(tmp_path, "a.vdub"), recover=False)
    yield w
    close_window(w)


def test_wipe_seam_follows_its_slider(qtbot, win):
    review = win.review
    win.model.set_frame(20)
    qtbot.waitUntil(lambda: review.last is not None and review.last.frame == 20)
    assert not review.wipe_slider.isVisible()
    win.set_review_mode("wipe")
    assert review.wipe_slider.isVisible()
    r = review.last
    review.wipe_slider.setValue(250)
    assert review.wipe_position == pytest.approx(0.25)
    img = review.main_image()
    x = int(round(0.25 * img.shape[1]))
    assert np.array_equal(img[:, :x], r.target[:, :x])          # original left of the seam
    assert np.array_equal(img[:, x + 1:], r.composite[:, x + 1:])
    review.set_wipe(0.8)
    assert review.wipe_slider.value() == 800
    win.set_review_mode("composite")
    assert not review.wipe_slider.isVisible()


def test_status_bar_shows_play_state_and_speed(qtbot, win):
    assert win.play_label.text() == "paused"
    win.transport.set_speed(0.5)
    assert win.play_label.text() == "paused 0.5x"
    win.act_play.trigger()
    assert win.play_label.text() == "playing 0.5x"
    win.act_play.trigger()
    assert win.play_label.text() == "paused 0.5x"
    from PySide6.QtWidgets import QToolBar

    main = next(tb for tb in win.findChildren(QToolBar) if tb.objectName() == "toolbar_main")
    toolbar = [a.text() for a in main.actions()]
    assert "Play / pause" in toolbar and "Next frame" in toolbar


def test_jobs_list_keeps_only_the_newest_finished(qtbot):
    panel = JobsPanel()
    qtbot.addWidget(panel)
    jobs = [panel.start(f"job {i}", lambda p: None) for i in range(8)]
    qtbot.waitUntil(lambda: all(j.state == "done" for j in jobs), timeout=10000)
    qtbot.wait(20)
    assert [j.name for j in panel.jobs] == [f"job {i}" for i in range(3, 8)]
    assert len(panel.rows) == JobsPanel.KEEP_FINISHED
    gate = threading.Event()
    running = panel.start("long", lambda p: gate.wait(10))
    panel.clear_button.click()
    assert panel.jobs == [running]                                 # a running job is never cleared
    gate.set()
    qtbot.waitUntil(lambda: running.state == "done", timeout=10000)


def test_new_project_form_says_what_is_missing(qtbot, tmp_path):
    from tests.clips import write_clip

    dlg = NewProjectDialog()
    qtbot.addWidget(dlg)
    dlg.accept()
    assert dlg.result() == 0 and "target" in dlg.error.text()
    write_clip(tmp_path / "t.mov")
    dlg.fields["target"].setText(str(tmp_path / "t.mov"))
    dlg.fields["dubber"].setText(str(tmp_path / "missing.mp4"))
    dlg.fields["folder"].setText(str(tmp_path / "new.vdub"))
    dlg.accept()
    assert dlg.result() == 0 and "missing.mp4 does not exist" in dlg.error.text()
    dlg.fields["dubber"].setText(str(tmp_path / "t.mov"))
    dlg.fields["folder"].setText(str(tmp_path))                    # exists already
    dlg.accept()
    assert dlg.result() == 0 and "already exists" in dlg.error.text()
    dlg.fields["folder"].setText(str(tmp_path / "new.vdub"))
    dlg.accept()
    assert dlg.result() == 1 and dlg.error.text() == ""


def test_closing_during_an_export_asks_first(qtbot, win, tmp_path):
    gate = threading.Event()
    session = win.session
    original = session.export

    def slow_export(output, fmt="mp4", progress=None, **options):
        while not gate.wait(0.02):
            progress.update(0, 1, "exporting")
        return original(output, fmt, progress, **options)

    session.export = slow_export
    job = win.start_export(tmp_path / "out.mp4", "mp4")
    asked = []
    win.confirm_stop_jobs = lambda jobs: asked.append([j.name for j in jobs]) or False
    win.close()
    assert asked == [["export mp4"]] and win.isVisible() and job.state == "running"
    win.confirm_stop_jobs = lambda jobs: True
    win.close()
    qtbot.waitUntil(lambda: job.state != "running", timeout=10000)
    assert job.state == "cancelled" and not win.isVisible()
    gate.set()


def test_unreadable_dub_audio_is_said(qtbot, win):
    def broken(rate=None):
        raise OSError("no audio stream in dub.wav")

    win.session.dub_audio = broken
    win.reload_audio()
    assert "no audio stream in dub.wav" in win.statusBar().currentMessage()
