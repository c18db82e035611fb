"""The timeline's keys work wherever the focus is in the window, and sit in the Timeline menu."""

from __future__ import annotations

from PySide6.QtCore import Qt

from vdub_studio.gui.timeline.view import KEY_ACTIONS, MERGE_GAP_S

from windows import close_window, fake_window, media_project


def test_timeline_keys_are_window_shortcuts(qtbot, tmp_path):
    from vdub_studio.core.events import LipEvent

    win = fake_window(qtbot)
    assert win.open_project(media_project(tmp_path, "a.vdub"), recover=False)
    doc = win.session.document
    from vdub_studio.core.commands import AddEventCommand

    for e in (LipEvent(0.4, 0.48, id="a"), LipEvent(0.52, 0.6, id="b"), LipEvent(2.0, 2.08, id="c")):
        win.controller.push(AddEventCommand(e))
    menu_texts = [a.text() for a in win.menuBar().actions()]
    assert "&Timeline" in menu_texts
    assert set(win.timeline_actions) == {m for _, _, m in KEY_ACTIONS}
    # the focus is on the review area, not the timeline
    win.activateWindow()
    qtbot.waitUntil(win.isActiveWindow)
    win.review.setFocus()
    qtbot.waitUntil(win.review.hasFocus)
    assert not win.timeline.hasFocus()
    qtbot.keyClick(win.review, Qt.Key.Key_N)
    assert win.model.selected_event == "a"
    qtbot.keyClick(win.review, Qt.Key.Key_V)
    assert doc.event("a").status.value == "verified"
    qtbot.keyClick(win.review, Qt.Key.Key_M)             # b starts 40 ms after a ends: merged
    assert [e.id for e in doc.events] == ["a", "c"] and doc.event("a").end == 0.6
    win.model.select_event("a", 0.4, 0.6)
    qtbot.keyClick(win.review, Qt.Key.Key_M)             # c is 1.4 s away: no merge
    assert 2.0 - 0.6 > MERGE_GAP_S and [e.id for e in doc.events] == ["a", "c"]
    qtbot.keyClick(win.review, Qt.Key.Key_Delete)
    assert [e.id for e in doc.events] == ["c"]
    # in a text field the letters and Delete are the field's, not the timeline's
    spin = win.inspector.widgets["w_b"]
    spin = getattr(spin, "spin", spin)
    win.docks["Inspector"].raise_()
    spin.setFocus()
    qtbot.waitUntil(spin.hasFocus)
    win.model.select_event("c", 2.0, 2.08)
    qtbot.keyClick(spin, Qt.Key.Key_Delete)
    qtbot.keyClick(spin, Qt.Key.Key_N)
    assert [e.id for e in doc.events] == ["c"] and win.model.selected_event == "c"
    steps = win.controller.stack.count()
    qtbot.keyClick(win.review, Qt.Key.Key_Z, Qt.KeyboardModifier.ControlModifier)
    assert [e.id for e in doc.events] == ["a", "c"] and win.controller.stack.index() == steps - 1
    close_window(win)
