"""The mouth-interior controls of the inspector: teeth frame and interior mode re-render the previews."""

from __future__ import annotations

from PySide6.QtCore import Qt

from test_main_window import project_dir, window  # noqa: F401 - fixtures


def test_teeth_frame_use_current_and_auto_are_undo_steps(qtbot, window):
    win = window
    session = win.sessions[-1]
    insp = win.inspector
    assert insp.teeth_label.text() == "auto" and not insp.teeth_auto.isEnabled()
    win.model.set_frame(30)
    rendered = len(session.rendered)
    n = win.controller.stack.count()
    qtbot.mouseClick(insp.teeth_current, Qt.MouseButton.LeftButton)
    assert session.project.teeth_frame == 30
    assert insp.teeth_label.text() == "frame 30" and insp.teeth_auto.isEnabled()
    assert win.controller.stack.count() == n + 1 and win.isWindowModified()
    # the renderer's teeth model is dropped (no motion update) and the current frame re-rendered
    assert getattr(session, "interior_dropped", 0) == 1
    assert 30 in session.rendered[rendered:] and win.review.last.frame == 30
    qtbot.mouseClick(insp.teeth_auto, Qt.MouseButton.LeftButton)
    assert session.project.teeth_frame is None and insp.teeth_label.text() == "auto"
    win.undo_action.trigger()
    assert session.project.teeth_frame == 30 and session.interior_dropped == 3
    win.undo_action.trigger()
    assert session.project.teeth_frame is None


def test_interior_mode_rerenders_without_motion_update(qtbot, window):
    win = window
    session = win.sessions[-1]
    win.model.set_frame(12)
    rendered, invalidated = len(session.rendered), len(session.invalidated)
    combo = win.inspector.widgets["interior_mode"]
    assert [combo.itemData(i) for i in range(combo.count())] == ["retrieved", "proxies"]
    assert [combo.itemText(i) for i in range(combo.count())] == ["actor's own frames", "built teeth (proxies)"]
    combo.setCurrentIndex(combo.findData("proxies"))
    assert session.project.params.interior_mode == "proxies"
    assert session.invalidated[invalidated:] and 12 in session.rendered[rendered:]
    assert "Teeth" in combo.toolTip()
