"""Mouth zoom: wheel zoom linked across target, dubber and composite, the Z framing, pixel presets."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from PySide6.QtCore import QPoint, QPointF, Qt
from PySide6.QtGui import QWheelEvent
from PySide6.QtWidgets import QApplication

from vdub_studio.gui.review import PreviewService, ReviewView
from vdub_studio.gui.review.framing import MOUTH_POINTS, MOUTH_SPAN
from vdub_studio.gui.timeline import TimeSelectionModel


def mouth_track(n: int, cx0: float, cy: float, width: float) -> SimpleNamespace:
    """A face track whose mouth (centre cx0 + frame/2, cy; ``width`` px wide) drifts right by 0.5 px a frame."""
    lm = np.zeros((n, 478, 3), np.float32)
    for f in range(n):
        cx = cx0 + f * 0.5
        left, right, top, bottom = MOUTH_POINTS
        lm[f, left, :2] = (cx - width / 2, cy)
        lm[f, right, :2] = (cx + width / 2, cy)
        lm[f, top, :2] = (cx, cy - 3)
        lm[f, bottom, :2] = (cx, cy + 3)
    return SimpleNamespace(n_frames=n, valid=np.ones(n, bool), landmarks=lm)


@pytest.fixture
def review(qtbot, session):
    n = session.timebase.n_frames
    session.target_track = mouth_track(n, 30.0, 30.0, 12.0)
    session.dubber_track = mouth_track(n, 20.0, 25.0, 8.0)
    model = TimeSelectionModel(session.timebase)
    view = ReviewView(session, PreviewService(session, synchronous=True), model)
    qtbot.addWidget(view)
    view.resize(960, 360)
    view.show()
    qtbot.waitExposed(view)
    model.set_frame(4)
    qtbot.wait(20)
    return view, model, session


def wheel(panel, steps: int = 1) -> None:
    vp = panel.view.viewport()
    pos = QPointF(vp.width() / 2, vp.height() / 2)
    ev = QWheelEvent(pos, QPointF(vp.mapToGlobal(QPoint(int(pos.x()), int(pos.y())))), QPoint(0, 0),
                     QPoint(0, 120 * steps), Qt.MouseButton.NoButton, Qt.KeyboardModifier.NoModifier,
                     Qt.ScrollPhase.NoScrollPhase, False)
    QApplication.sendEvent(vp, ev)


def test_wheel_zoom_is_linked_across_the_three_viewers(review):
    view, model, session = review
    comp, target, dubber = (view.panels[n] for n in ("composite", "target", "dubber"))
    before = comp.view_rect()[2]
    wheel(comp, 3)
    after = comp.view_rect()
    assert after[2] < before * 0.8 and view.zoom_mode == "manual"
    # target shows the same pixels as the composite (same clip), the dubber the same framing of its mouth
    assert target.view_rect() == pytest.approx(after, abs=0.5)
    t_m, d_m = view._anchors(["composite", "dubber"]).values()
    rel_c = ((after[0] - t_m[0]) / t_m[2], (after[1] - t_m[1]) / t_m[2], after[2] / t_m[2])
    d = dubber.view_rect()
    rel_d = ((d[0] - d_m[0]) / d_m[2], (d[1] - d_m[1]) / d_m[2], d[2] / d_m[2])
    assert rel_d == pytest.approx(rel_c, abs=0.05)
    # a wheel in the dubber's panel drives the others the same way
    wheel(dubber, -2)
    assert comp.view_rect()[2] > after[2]


def test_mouth_framing_follows_the_mouth_and_presets(review):
    view, model, session = review
    comp, dubber = view.panels["composite"], view.panels["dubber"]
    assert view.frame_mouth() and view.zoom_mode == "mouth"
    cx, cy, span = comp.view_rect()
    assert (cx, cy) == pytest.approx((30.0 + 4 * 0.5 + 0.5, 30.5), abs=0.6)
    assert span == pytest.approx(MOUTH_SPAN * 12.0, rel=0.02)
    dx, dy, dspan = dubber.view_rect()
    assert (dx, dy) == pytest.approx((20.0 + 4 * 0.5 + 0.5, 25.5), abs=0.6)
    assert dspan == pytest.approx(MOUTH_SPAN * 8.0, rel=0.02)
    model.set_frame(20)                     # the mouth moved 8 px right: the framing went with it
    assert comp.view_rect()[0] == pytest.approx(30.0 + 20 * 0.5 + 0.5, abs=0.6)
    for ratio in (1.0, 2.0, 4.0):
        view.set_pixel_ratio(ratio)
        assert comp.screen_px_per_image_px() == pytest.approx(ratio, rel=0.02)
        assert comp.view_rect()[0] == pytest.approx(30.0 + 20 * 0.5 + 0.5, abs=0.6)   # still on the mouth
    view.zoom_by(2.0)
    assert comp.screen_px_per_image_px() == pytest.approx(8.0, rel=0.02)
    view.fit()
    (x0, x1), (y0, y1) = comp.vb.viewRange()
    assert x0 <= 0.5 and x1 >= 63.5 and y0 <= 0.5 and y1 >= 47.5


def test_without_a_track_z_says_so_and_fit_stays(qtbot, session):
    model = TimeSelectionModel(session.timebase)
    view = ReviewView(session, PreviewService(session, synchronous=True), model)
    qtbot.addWidget(view)
    view.show()
    model.set_frame(3)
    assert not view.frame_mouth() and view.zoom_mode == "fit"
    view.zoom_by(2.0)                      # an untracked clip still zooms, about the picture centre
    assert view.zoom_mode == "manual"


def test_window_keys_drive_the_zoom(qtbot, tmp_path):
    from windows import close_window, fake_window, media_project

    win = fake_window(qtbot)
    assert win.open_project(media_project(tmp_path, "a.vdub"), recover=False)
    win.activateWindow()
    qtbot.waitUntil(win.isActiveWindow)
    win.review.setFocus()
    qtbot.keyClick(win.review, Qt.Key.Key_Z)
    assert win.review.zoom_mode == "fit" and "no tracked mouth" in win.statusBar().currentMessage()
    n = win.session.timebase.n_frames
    win.session.target_track = mouth_track(n, 30.0, 30.0, 12.0)
    win.session.dubber_track = mouth_track(n, 20.0, 25.0, 8.0)
    qtbot.keyClick(win.review, Qt.Key.Key_Z)
    assert win.review.zoom_mode == "mouth"
    qtbot.keyClick(win.review, Qt.Key.Key_2, Qt.KeyboardModifier.ControlModifier | Qt.KeyboardModifier.AltModifier)
    assert win.review.panels["composite"].screen_px_per_image_px() == pytest.approx(2.0, rel=0.02)
    qtbot.keyClick(win.review, Qt.Key.Key_Z, Qt.KeyboardModifier.ShiftModifier)
    assert win.review.zoom_mode == "fit"
    close_window(win)
