"""The picture first: viewer share after every project open, panes that fit, docks, saved layouts, 1280x720."""

from __future__ import annotations

import pytest
from PySide6.QtCore import QRect, Qt

from vdub_studio.gui.main_window import MainWindow
from vdub_studio.gui.settings import AppSettings
from vdub_studio.gui.window_layout import (RIGHT_DOCKS, VIEWER_FRACTION, dock_sizes, dock_tab_bars, fits_screen,
                                           viewer_fraction)

from conftest import FakeSession
from windows import close_window, fake_window, media_project


def _settle(qtbot, win) -> None:
    qtbot.wait(30)
    win.layout().activate()


def _panes_fit(win) -> None:
    """Every visible pane shows its whole image (scaled to fit, never cropped) and they share the width."""
    shown = [p for p in win.review.panels.values() if p.isVisible()]
    widths = {p.width() for p in shown}
    assert max(widths) - min(widths) <= 2, widths
    for p in shown:
        w, h = p.image_size()
        (x0, x1), (y0, y1) = p.vb.viewRange()
        assert x0 <= 0.5 and x1 >= w - 0.5 and y0 <= 0.5 and y1 >= h - 0.5, (p.vb.viewRange(), w, h)
        assert p.view.width() <= p.width() and p.title.width() <= p.width()


@pytest.mark.parametrize("size", [(1600, 1000), (1280, 720)])
def test_viewers_get_the_width_after_new_reopen_and_recovery(qtbot, tmp_path, size):
    win = fake_window(qtbot)
    win.resize(*size)
    _settle(qtbot, win)
    # New project
    target, dubber = tmp_path / "t.mp4", tmp_path / "d.mp4"
    target.write_bytes(b"t")
    dubber.write_bytes(b"d")
    assert win.create_project(tmp_path / "new.vdub", target, dubber)
    _settle(qtbot, win)
    assert viewer_fraction(win) >= VIEWER_FRACTION
    _panes_fit(win)
    # the user squeezes the viewers by dragging the dock column wide, then reopens
    win.resizeDocks([win.docks["Inspector"]], [int(size[0] * 0.7)], Qt.Orientation.Horizontal)
    _settle(qtbot, win)
    assert viewer_fraction(win) < VIEWER_FRACTION
    assert win.open_project(media_project(tmp_path, "b.vdub"), recover=False)
    _settle(qtbot, win)
    assert viewer_fraction(win) >= VIEWER_FRACTION
    _panes_fit(win)
    # crash recovery: an autosave newer than the save
    from vdub_studio.core.commands import AddEventCommand
    from vdub_studio.core.events import LipEvent

    win.controller.push(AddEventCommand(LipEvent(0.4, 0.5, id="x")))
    assert win.autosave()
    win.controller.stack.setClean()
    assert win.open_project(win.session.project.folder, recover=True)
    _settle(qtbot, win)
    assert win._recovered and viewer_fraction(win) >= VIEWER_FRACTION
    _panes_fit(win)
    assert win.statusBar().geometry().bottom() < win.height()   # the status bar is on the window
    close_window(win)


def test_usable_at_1280x720(qtbot, tmp_path):
    win = fake_window(qtbot)
    assert win.open_project(media_project(tmp_path, "a.vdub"), recover=False)
    win.resize(1280, 720)
    _settle(qtbot, win)
    assert win.minimumSizeHint().height() <= 600   # the window shrinks to 720 with room to spare
    assert win.height() == 720 and win.statusBar().isVisible()
    assert win.statusBar().geometry().bottom() <= 720
    # every tier is tall enough for its labels, the events tier above its time axis
    plots = win.timeline.plots
    for name in ("words", "phones"):
        assert plots[name].height() >= 18
    events = plots["events"]
    assert events.getViewBox().height() >= 16
    vb, axis = events.getViewBox(), events.getAxis("bottom")
    assert vb.pos().y() + vb.height() <= axis.pos().y() + 1 and axis.height() >= 24
    # the separator above the timeline moves: the timeline can be made taller and shorter
    heights = []
    for h in (320, 200):
        win.resizeDocks([win.docks["Timeline"]], [h], Qt.Orientation.Vertical)
        _settle(qtbot, win)
        heights.append(win.docks["Timeline"].height())
    assert heights[0] - heights[1] >= 100, heights
    close_window(win)


def test_dock_tabs_show_whole_names_at_1280x720(qtbot, tmp_path):
    win = fake_window(qtbot)
    win.resize(1280, 720)
    assert win.open_project(media_project(tmp_path, "a.vdub"), recover=False)
    win.reset_layout()
    _settle(qtbot, win)
    assert not win.docks["Shots"].isVisible()          # no reel open: no shot list tab
    bars = [b for b in dock_tab_bars(win) if b.isVisible() and b.count() > 1]
    right = [b for b in bars if b.tabText(0) in RIGHT_DOCKS]
    assert len(right) == 1 and right[0].count() == 5, [[b.tabText(i) for i in range(b.count())] for b in bars]
    for bar in bars:
        for i in range(bar.count()):
            assert bar.tabRect(i).width() >= bar.tabSizeHint(i).width(), bar.tabText(i)   # not elided
            assert bar.tabRect(i).right() <= bar.width(), bar.tabText(i)                 # shown without scrolling
    assert viewer_fraction(win) >= VIEWER_FRACTION
    close_window(win)


def test_saved_layout_only_when_it_fits_the_screen(qtbot, tmp_path):
    screen = None
    win = fake_window(qtbot)
    screen = win.screen().availableGeometry()
    win.resize(screen.width() - 100, screen.height() - 100)
    win.move(screen.topLeft())
    _settle(qtbot, win)
    geometry, state = bytes(win.saveGeometry().data()), bytes(win.saveState().data())
    close_window(win)
    settings = AppSettings(organisation="VDubTest", application="gui-tests", audio_enabled=False,
                           jobs_in_process=False, window_geometry=geometry, window_state=state)
    fits = MainWindow(settings, session_factory=FakeSession, synchronous=True)
    qtbot.addWidget(fits)
    assert fits._sized and fits.width() == screen.width() - 100    # restored
    close_window(fits)
    big = MainWindow(AppSettings(organisation="VDubTest", application="gui-tests"), synchronous=True)
    qtbot.addWidget(big)
    big.resize(screen.width() + 800, screen.height() + 400)   # saved on a larger monitor
    big_geometry = bytes(big.saveGeometry().data())
    close_window(big)
    settings.window_geometry = big_geometry
    win = MainWindow(settings, session_factory=FakeSession, synchronous=True)
    qtbot.addWidget(win)
    assert not win._sized        # not restored: the default layout is applied at the first show
    assert win.width() <= screen.width() and win.height() <= screen.height()
    close_window(win)
    assert fits_screen(QRect(0, 0, 800, 600), QRect(0, 0, 1280, 720))
    assert not fits_screen(QRect(0, 0, 1600, 1000), QRect(0, 0, 1280, 720))


def test_reset_layout_and_dock_sizes(qtbot, tmp_path):
    win = fake_window(qtbot)
    win.resize(1600, 1000)
    assert win.open_project(media_project(tmp_path, "a.vdub"), recover=False)
    _settle(qtbot, win)
    win.docks["Inspector"].setFloating(True)
    win.docks["Timeline"].hide()
    _settle(qtbot, win)
    win.reset_layout()
    _settle(qtbot, win)
    assert not win.docks["Inspector"].isFloating() and win.docks["Timeline"].isVisible()
    assert viewer_fraction(win) >= VIEWER_FRACTION
    right, bottom = dock_sizes(1600, 1000)
    assert abs(win.docks["Events"].width() - right) <= 12
    assert abs(win.docks["Timeline"].height() - bottom) <= 40, (win.docks["Timeline"].height(), bottom)
    assert "Reset layout" in [a.text() for a in win.menuBar().actions()[2].menu().actions()]
    close_window(win)


def test_restores_maximised(qtbot):
    settings = AppSettings(organisation="VDubTest", application="gui-tests", window_maximised=True)
    win = MainWindow(settings, synchronous=True)
    qtbot.addWidget(win)
    win.show_restored()
    qtbot.waitUntil(win.isMaximized)
    win.close()
    assert settings.window_maximised
    win2 = MainWindow(settings, synchronous=True)
    qtbot.addWidget(win2)
    win2.show_restored()
    win2.showNormal()
    qtbot.waitUntil(lambda: not win2.isMaximized())
    win2.close()
    assert not settings.window_maximised
