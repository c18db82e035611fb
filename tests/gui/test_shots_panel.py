"""The Shots dock's panel on a bare shot list: filter, rows updated in place, progress, Enter opens, notes edited."""

from __future__ import annotations

from PySide6.QtCore import Qt

from vdub_studio.core.reel import Shot, ShotStatus
from vdub_studio.gui.shots_panel import COLUMNS, PROGRESS_ROLE, ShotsPanel

S = ShotStatus
SHOTS = [Shot("shot_01", 0, 75, status=S.NEEDS_REVIEW, error="the script does not fit the speech"),
         Shot("shot_02", 75, 175, status=S.ANALYSED, face=1, face_auto=False, notes="late closure at 00:04"),
         Shot("shot_03", 175, 250, status=S.APPROVED),
         Shot("shot_04", 250, 290, status=S.SKIPPED, skip_reason="no face in the shot"),
         Shot("shot_05", 290, 330)]
TC = {s.name: (f"in {s.start}", f"out {s.stop}") for s in SHOTS}


def _panel(qtbot) -> ShotsPanel:
    panel = ShotsPanel()
    qtbot.addWidget(panel)
    panel.resize(300, 400)
    panel.show()
    panel.set_reel("EP101", SHOTS, TC)
    return panel


def test_filter_counts_and_rows(qtbot):
    panel = _panel(qtbot)
    assert [panel.filter.itemText(i) for i in range(panel.filter.count())] == [
        "all (5)", "needs review (2)", "approved (1)", "pending (1)", "skipped (1)"]
    panel.filter.setCurrentIndex(1)
    assert panel.visible_shots() == ["shot_01", "shot_02"]
    m = panel.model
    col = {c: i for i, c in enumerate(COLUMNS)}
    assert m.index(0, col["Status"]).data() == "needs review: the script does not fit the speech"
    assert m.index(1, col["Face"]).data() == "no. 1 from the left (editor)"
    assert m.index(1, col["Notes"]).data() == "late closure at 00:04" and m.index(1, col["In"]).data() == "in 75"
    # a new status of the same shots updates the row in place: the filter and the current row stay
    panel.select_shot("shot_02")
    panel.set_reel("EP101", [SHOTS[0], Shot("shot_02", 75, 175, status=S.APPROVED), *SHOTS[2:]], TC)
    assert panel.visible_shots() == ["shot_01"] and panel.filter.currentText() == "needs review (1)"
    panel.set_filter("approved")
    assert panel.visible_shots() == ["shot_02", "shot_03"]


def test_progress_is_drawn_in_the_row_and_enter_opens(qtbot):
    panel = _panel(qtbot)
    m = panel.model
    status = COLUMNS.index("Status")
    m.set_progress("shot_05", 0.4, "tracking faces")
    assert m.index(4, status).data() == "tracking faces 40 %" and m.index(4, status).data(PROGRESS_ROLE)[0] == 0.4
    panel.grab()                                       # the delegate paints a progress bar
    m.set_progress("shot_05", None)
    assert m.index(4, status).data() == "pending" and m.index(4, status).data(PROGRESS_ROLE) is None
    m.set_current("shot_03")
    assert m.index(2, 1).data(Qt.ItemDataRole.FontRole).bold() and m.index(1, 1).data(Qt.ItemDataRole.FontRole) is None
    opened = []
    panel.open_requested.connect(opened.append)
    panel.select_shot("shot_04")
    panel.table.setFocus()
    qtbot.keyClick(panel.table, Qt.Key.Key_Return)
    assert opened == ["shot_04"]
    assert panel.selected_shots() == ["shot_04"]


def test_notes_are_edited_in_their_cell_and_enter_there_does_not_open(qtbot):
    panel = _panel(qtbot)
    notes = COLUMNS.index("Notes")
    edited, opened = [], []
    panel.note_edited.connect(lambda name, text: edited.append((name, text)))
    panel.open_requested.connect(opened.append)
    assert panel.model.flags(panel.model.index(1, notes)) & Qt.ItemFlag.ItemIsEditable
    assert not panel.model.flags(panel.model.index(1, 1)) & Qt.ItemFlag.ItemIsEditable
    index = panel.proxy.mapFromSource(panel.model.index(1, notes))
    panel.table.setCurrentIndex(index)
    panel.table.setFocus()
    qtbot.keyClick(panel.table, Qt.Key.Key_Return)             # Enter on Notes edits, it does not open the shot
    editor = panel.table.focusWidget()
    assert panel.table.state() == panel.table.State.EditingState and editor is not panel.table
    editor.selectAll()
    qtbot.keyClicks(editor, "closure  late at 00:04:12")
    qtbot.keyClick(editor, Qt.Key.Key_Return)
    qtbot.waitUntil(lambda: bool(edited), timeout=3000)           # the delegate commits on a queued call
    assert edited == [("shot_02", "closure late at 00:04:12")] and opened == []   # one line, spaces folded
    # the same text again is no edit; the model shows what the reel holds until the controller saves
    assert panel.model.setData(panel.model.index(1, notes), "late closure at 00:04")
    assert edited == [("shot_02", "closure late at 00:04:12")]
    assert panel.model.index(1, notes).data() == "late closure at 00:04"
    assert panel.model.setData(panel.model.index(0, notes), "jaw\tlate\n at 1 s")
    assert edited[-1] == ("shot_01", "jaw late at 1 s")
    # elsewhere on the row Enter still opens the shot
    panel.table.setCurrentIndex(panel.proxy.mapFromSource(panel.model.index(1, 1)))
    qtbot.keyClick(panel.table, Qt.Key.Key_Return)
    assert opened == ["shot_02"]
