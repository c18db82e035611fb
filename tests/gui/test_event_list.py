"""The event list and the review queue: a table edited through the undo stack, linked with the timeline."""

from __future__ import annotations

import pytest
from PySide6.QtCore import Qt

from vdub_studio.core.commands import AddEventCommand
from vdub_studio.core.events import EventKind, EventSource, EventStatus, LipEvent
from vdub_studio.gui.event_list import COLUMNS
from vdub_studio.gui.timeline.items import EventItem

from windows import close_window, fake_window, media_project


@pytest.fixture
def win(qtbot, tmp_path):
    w = fake_window(qtbot)
    assert w.open_project(media_project(tmp_path, "a.vdub"), recover=False)
    for e in (LipEvent(0.6, 0.8, id="a", label="B"), LipEvent(1.2, 1.32, id="b", kind=EventKind.LABIODENTAL),
              LipEvent(2.0, 2.2, id="c", status=EventStatus.VERIFIED, source=EventSource.MANUAL)):
        w.controller.push(AddEventCommand(e))
    w.controller.stack.setClean()
    yield w
    close_window(w)


def cell(panel, row: int, col: str):
    return panel.proxy.index(row, COLUMNS.index(col))


def test_table_rows_edits_and_undo(qtbot, win):
    panel, doc = win.event_list, win.session.document
    assert panel.proxy.rowCount() == 3
    assert [panel.proxy.data(cell(panel, 0, c)) for c in COLUMNS] == [
        "0.600", "0.800", "00:00:00:15", "closure (p b m)", "script", "automatic", "B"]
    steps = win.controller.stack.count()
    # a typed end: snapped to a frame, one undoable boundary move
    assert panel.proxy.setData(cell(panel, 0, "end"), "0.87")
    assert doc.event("a").end == pytest.approx(0.88) and doc.event("a").status is EventStatus.EDITED
    assert win.controller.stack.count() == steps + 1
    assert win.controller.stack.undoText() == "Move event end"
    # a start typed as a timecode
    assert panel.proxy.setData(cell(panel, 0, "start"), "00:00:00:14")
    assert doc.event("a").start == pytest.approx(0.56)
    # past the next event: refused with a reason, nothing changed
    assert not panel.proxy.setData(cell(panel, 0, "end"), "1.5")
    assert doc.event("a").end == pytest.approx(0.88) and "between" in win.statusBar().currentMessage()
    assert panel.proxy.setData(cell(panel, 1, "kind"), "rounding")
    assert doc.event("b").kind is EventKind.ROUNDING
    assert panel.proxy.setData(cell(panel, 1, "status"), "verified")
    assert win.verified_label.text() == "2 of 3 verified" and panel.count.text() == "2 of 3 verified"
    win.controller.stack.undo()
    assert doc.event("b").status is not EventStatus.VERIFIED and win.verified_label.text() == "1 of 3 verified"
    # not editable: the source and the timecode
    assert not (panel.proxy.flags(cell(panel, 0, "source")) & Qt.ItemFlag.ItemIsEditable)


def test_sorting_filter_and_linked_selection(qtbot, win):
    panel = win.event_list
    panel.view.sortByColumn(COLUMNS.index("start"), Qt.SortOrder.DescendingOrder)
    assert panel.visible_ids() == ["c", "b", "a"]
    panel.view.sortByColumn(COLUMNS.index("status"), Qt.SortOrder.AscendingOrder)
    assert panel.visible_ids()[-1] == "c"
    panel.view.sortByColumn(COLUMNS.index("start"), Qt.SortOrder.AscendingOrder)
    panel.set_unverified_only(True)
    assert panel.visible_ids() == ["a", "b"]
    # a row click selects the event everywhere and puts the playhead on its first frame
    panel.view.setCurrentIndex(cell(panel, 1, "start"))
    assert win.model.selected_event == "b" and win.model.frame == 30
    assert win.timeline.event_items["b"].selected
    # the timeline's selection selects the row
    win.model.select_event("a", 0.6, 0.8)
    assert panel.view.selectionModel().selectedRows()[0].row() == 0
    # verifying in the timeline takes the row out of the queue
    win.timeline.toggle_verified()
    assert panel.visible_ids() == ["b"]


def test_review_queue_walk_says_when_done(qtbot, win):
    tl = win.timeline
    assert tl.next_unverified() == "a" and win.model.frame == 15
    assert win.review.panels["composite"].badge.text() == "CLOSED"    # N lands on the badge, not a frame early
    assert tl.next_unverified() == "b"
    assert tl.previous_unverified() == "a"
    assert tl.previous_unverified() == "b"          # wraps
    for eid in ("a", "b"):
        win.model.select_event(eid)
        tl.toggle_verified()
    assert tl.next_unverified() == ""
    assert win.statusBar().currentMessage() == "all 3 events are verified"
    assert win.verified_label.text() == "3 of 3 verified"
    win.model.select_event("")
    tl.delete_selected()
    assert "select an event first" in win.statusBar().currentMessage()


def test_status_styles_differ_and_selection_is_clear(qtbot, win):
    items = win.timeline.event_items
    auto, edited, verified = items["a"], items["b"], items["c"]
    win.controller.push(__import__("vdub_studio.core.commands", fromlist=["x"]).SetEventStatusCommand(
        "b", EventStatus.EDITED))
    pens = {i.status: (i._pen.color().name(), i._pen.style(), i._pen.widthF()) for i in (auto, edited, verified)}
    assert len(set(pens.values())) == 3
    assert pens[EventStatus.AUTOMATIC][1] == Qt.PenStyle.DashLine
    assert verified.label.startswith("\u2713")
    assert auto._brush.color().alpha() < edited._brush.color().alpha()
    win.model.select_event("a", 0.6, 0.8)
    assert auto.selected and auto._brush.color().alpha() >= 200
    assert isinstance(auto, EventItem)
    # after a drag preview the item follows; the selection shading follows an edit
    auto.preview("end", 0.92)
    assert auto.end == pytest.approx(0.92)
    from vdub_studio.core.commands import MoveBoundaryCommand

    win.controller.push(MoveBoundaryCommand("a", "end", 0.96))
    assert win.model.selection == pytest.approx((0.6, 0.96))
    assert win.timeline.selection_region.getRegion() == pytest.approx((0.6, 0.96))


def test_menus_show_the_active_mode_and_speed_and_long_closures_are_said(qtbot, win):
    win.set_review_mode("wipe")
    assert win.layout_actions["wipe"].isChecked() and not win.layout_actions["side_by_side"].isChecked()
    win.set_review_mode("side_by_side")
    widths = {p.width() for p in win.review.panels.values()}
    assert max(widths) - min(widths) <= 2          # equal again after switching modes
    win.transport.set_speed(0.5)
    assert win.speed_actions[0.5].isChecked() and not win.speed_actions[1.0].isChecked()
    assert win.audio_label.text().startswith("sound: off")
    # a closure dragged to 600 ms is accepted, and said
    win.timeline.signals.boundary_move_requested.emit("a", "end", 1.2)
    assert win.session.document.event("a").end == pytest.approx(1.2)
    assert "lasts 600 ms" in win.statusBar().currentMessage()
    panel = win.event_list
    win.statusBar().clearMessage()
    assert panel.proxy.setData(cell(panel, 0, "end"), "0.72")       # 120 ms: nothing to say
    assert win.statusBar().currentMessage() == ""
    assert panel.proxy.setData(cell(panel, 2, "end"), "2.6")        # c: 600 ms, typed in the table
    assert "lasts 600 ms" in win.statusBar().currentMessage()
