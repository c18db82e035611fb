"""NLE transport and time: Space, J/K/L, I/O, Home/End, Up/Down, timecode, Go to, the ruler, the cheat sheet."""

from __future__ import annotations

import pytest
from PySide6.QtCore import Qt
from PySide6.QtGui import QKeySequence

from vdub_studio.core.commands import AddEventCommand
from vdub_studio.core.events import LipEvent
from vdub_studio.gui.review import PlaybackClock, Transport
from vdub_studio.gui.timeline import TimeSelectionModel

from helpers import drag, view_point
from windows import close_window, fake_window, media_project

A = Qt.KeyboardModifier.AltModifier
S = Qt.KeyboardModifier.ShiftModifier


class FakeTime:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self):
        return self.t


@pytest.fixture
def win(qtbot, tmp_path):
    w = fake_window(qtbot)
    assert w.open_project(media_project(tmp_path, "a.vdub"), recover=False)
    for e in (LipEvent(0.6, 0.8, id="a"), LipEvent(1.6, 1.8, id="b")):
        w.controller.push(AddEventCommand(e))
    w.activateWindow()
    qtbot.waitUntil(w.isActiveWindow)
    w.review.setFocus()
    qtbot.waitUntil(w.review.hasFocus)
    yield w
    close_window(w)


def test_jkl_shuttle_and_space(qtbot, win):
    tr = win.transport
    key = lambda k, mod=Qt.KeyboardModifier.NoModifier: qtbot.keyClick(win.review, k, mod)  # noqa: E731
    key(Qt.Key.Key_L)
    assert tr.playing and tr.direction == 1 and tr.speed == 1.0
    key(Qt.Key.Key_L)
    assert tr.speed == 2.0
    key(Qt.Key.Key_L)
    key(Qt.Key.Key_L)
    key(Qt.Key.Key_L)
    assert tr.speed == 8.0          # 1, 2, 4, 8 and no faster
    key(Qt.Key.Key_K)
    assert not tr.playing
    win.model.set_frame(40)
    key(Qt.Key.Key_J)
    assert tr.direction == -1 and tr.speed == 1.0 and win.play_label.text() == "playing backward"
    key(Qt.Key.Key_J)
    assert tr.direction == -1 and tr.speed == 2.0
    key(Qt.Key.Key_Space)
    assert not tr.playing
    key(Qt.Key.Key_Space)
    assert tr.playing and tr.direction == 1 and tr.speed == 1.0   # Space plays forward at 1x
    key(Qt.Key.Key_Space)
    assert not tr.playing


def test_reverse_playback_runs_to_the_first_frame():
    from fractions import Fraction

    from vdub_studio.core.timebase import Timebase

    model = TimeSelectionModel(Timebase(Fraction(25), 75))
    now = FakeTime()
    tr = Transport(model, audio_enabled=False, clock=PlaybackClock(now))
    model.set_frame(50)
    tr.shuttle(-1)
    tr.shuttle(-1)                  # 2x backward
    now.t += 0.5
    tr.tick()
    assert model.playhead == pytest.approx(2.0 - 1.0)
    now.t += 1.0
    tr.tick()
    assert model.playhead == 0.0 and not tr.playing


def test_marks_home_end_events_and_timecode(qtbot, win):
    key = lambda k, mod=Qt.KeyboardModifier.NoModifier: qtbot.keyClick(win.review, k, mod)  # noqa: E731
    m = win.model
    key(Qt.Key.Key_End)
    assert m.frame == 74 and m.playhead == pytest.approx(2.96)
    assert "00:00:02:24" in win.frame_label.text()
    win.set_time_display("seconds")
    assert win.frame_label.text().startswith("2.960 s") and "3.000" not in win.frame_label.text()
    win.set_time_display("frames")
    assert win.frame_label.text() == "frame 74 (last 74)"
    win.set_time_display("timecode")
    key(Qt.Key.Key_Home)
    assert m.frame == 0 and win.frame_label.text().startswith("00:00:00:00")
    # Up/Down (and Alt+Left/Right): the event edges, frames 15, 20, 40, 45
    key(Qt.Key.Key_Down)
    assert m.frame == 15
    key(Qt.Key.Key_Down)
    assert m.frame == 20
    key(Qt.Key.Key_Right, A)
    assert m.frame == 40
    key(Qt.Key.Key_Up)
    assert m.frame == 20
    key(Qt.Key.Key_Left, A)
    assert m.frame == 15
    # I/O marks: in at frame 10, out at the end of frame 19; play in to out
    m.set_frame(10)
    key(Qt.Key.Key_I)
    m.set_frame(19)
    key(Qt.Key.Key_O)
    assert m.marked_range() == pytest.approx((0.4, 0.8))
    assert all(r.isVisible() for r in win.timeline.mark_regions)
    assert win.timeline.mark_regions[0].getRegion() == pytest.approx((0.4, 0.8))
    key(Qt.Key.Key_Home)
    key(Qt.Key.Key_I, S)
    assert m.frame == 10
    key(Qt.Key.Key_O, S)
    assert m.frame == 19
    win.act_play_marked.trigger()
    assert win.transport.playing and win.transport.range == pytest.approx((0.4, 0.8))
    key(Qt.Key.Key_K)
    key(Qt.Key.Key_X, A)
    assert m.marked_range() is None and not win.timeline.mark_regions[0].isVisible()
    # Go to (Ctrl+G's parsing)
    assert win.go_to_position("00:00:01:05") and m.frame == 30
    assert win.go_to_position("2.5s") and m.frame == 62
    assert not win.go_to_position("later") and m.frame == 62
    assert "not a timecode" in win.statusBar().currentMessage()


def test_source_timecode_is_shown(qtbot, tmp_path):
    from vdub_studio.core.project import Project

    from tests.clips import write_clip

    write_clip(tmp_path / "tc.mov", "01:00:10:05")
    folder = Project.create(tmp_path / "tc.vdub", tmp_path / "tc.mov", tmp_path / "tc.mov").folder
    win = fake_window(qtbot)
    assert win.open_project(folder, recover=False)
    assert win.model.tc_start == timecode_frames("01:00:10:05")
    assert win.frame_label.text().startswith("01:00:10:05")
    win.model.set_frame(20)
    assert win.frame_label.text().startswith("01:00:11:00")
    assert win.go_to_position("01:00:10:15") and win.model.frame == 10
    assert win.timeline.ruler.tickStrings([0.8], 1, 1) == ["01:00:11:00"]
    close_window(win)


def timecode_frames(tc: str) -> int:
    from vdub_studio.core.timecode import timecode_to_frame

    return timecode_to_frame(tc, 25)


def test_ruler_click_snaps_and_drag_scrubs(qtbot, win):
    g = win.timeline.graphics
    plot = win.timeline.plots["events"]
    axis = win.timeline.ruler
    seen = []
    win.model.playhead_moved.connect(seen.append)

    def on_ruler(t):
        p = view_point(g, plot, t, 0.5)
        p.setY(g.mapFromScene(axis.sceneBoundingRect().center()).y())
        return p

    from helpers import click

    click(g, on_ruler(1.23))
    assert win.model.frame == 30 and win.model.playhead == pytest.approx(1.2)   # on the frame, not at 1.23
    seen.clear()
    drag(g, on_ruler(0.5), on_ruler(2.0), steps=6)
    assert len(set(seen)) >= 4          # the playhead followed the drag
    assert win.model.frame == 50 and win.model.window[0] == pytest.approx(0.0)   # scrubbed, not panned


def test_shortcuts_are_unique_and_listed(qtbot, win):
    from PySide6.QtGui import QAction

    owners: dict[str, str] = {}
    for act in win.findChildren(QAction):
        for k in act.shortcuts():
            text = k.toString()
            assert text not in owners, f"{text} is both {owners[text]!r} and {act.text()!r}"
            owners[text] = act.text()
    for k in ("Space", "J", "K", "L", "I", "O", "Home", "End", "Up", "Down", "Ctrl+G"):
        assert k in owners, k
    assert owners["K"] == "Stop" and owners["Space"] == "Play / pause"
    timeline_keys = {QKeySequence(k).toString() for a in win.timeline_actions.values() for k in a.shortcuts()}
    assert not timeline_keys & {"J", "K", "L", "I", "O", "Space", "Home", "End", "Up", "Down", "Left", "Right"}
    dlg = win.show_shortcuts()
    rows = win.shortcut_rows()
    assert ("Playback", "Stop", "K") in rows and dlg.findChild(type(dlg.children()[-1])) is not None
    assert any(r[1] == "Kind: labiodental" and r[2] for r in rows)
    dlg.close()
