"""The QUndoStack adapter and the typed settings object."""

from __future__ import annotations

from vdub_studio.core.commands import DeleteEventCommand, Document, MoveBoundaryCommand, SetGainCommand
from vdub_studio.gui.app import qt_plugin_hygiene
from vdub_studio.gui.settings import AppSettings
from vdub_studio.gui.undo import EditController


def test_adapter_merges_one_gesture_and_refuses_bad_edits(qtbot, session):
    doc = Document(session.project, session.timebase)
    ctl = EditController(doc)
    failed = []
    ctl.edit_failed.connect(failed.append)
    for t in (0.84, 0.88, 0.92):   # three drags of one boundary: three steps
        assert ctl.push(MoveBoundaryCommand("a", "end", t))
    assert ctl.stack.count() == 3 and doc.event("a").end == 0.92
    assert not ctl.push(MoveBoundaryCommand("a", "end", 0.1))
    assert failed and "after its start" in failed[0] and ctl.stack.count() == 3
    assert not ctl.push(MoveBoundaryCommand("zzz", "end", 1.0))
    for g in (1.1, 1.2, 1.3):      # one spin-box gesture: one step
        ctl.push(SetGainCommand("jawOpen", g, gesture=7))
    ctl.push(SetGainCommand("jawOpen", 1.4))   # a later committed value: its own step
    assert ctl.stack.count() == 5
    ctl.stack.undo()
    assert doc.gains == {"jawOpen": 1.3}
    ctl.stack.undo()
    assert doc.gains == {}
    ctl.stack.undo()
    assert doc.event("a").end == 0.88
    ctl.stack.undo()
    ctl.stack.undo()
    assert doc.event("a").end == 0.8
    ctl.stack.redo()
    assert doc.event("a").end == 0.84


def test_move_delete_undo_move_is_two_steps(qtbot, session):
    doc = Document(session.project, session.timebase)
    ctl = EditController(doc)
    ctl.push(MoveBoundaryCommand("a", "end", 0.84))
    ctl.push(DeleteEventCommand("a"))
    ctl.stack.undo()
    ctl.push(MoveBoundaryCommand("a", "end", 0.92))
    assert ctl.stack.count() == 2 and ctl.stack.index() == 2
    ctl.stack.undo()
    assert doc.event("a").end == 0.84
    ctl.stack.undo()
    assert doc.event("a").end == 0.8


def test_gesture_clock_groups_a_burst_of_one_control():
    from vdub_studio.gui.undo import GestureClock

    now = [0.0]
    g = GestureClock(gap_s=1.0, clock=lambda: now[0])
    tokens = []
    for t, key in ((0.0, "w_f"), (0.4, "w_f"), (1.2, "w_f"), (1.3, "w_m"), (3.0, "w_m")):
        now[0] = t
        tokens.append(g.token(key))
    assert tokens[0] == tokens[1] == tokens[2]        # steps less than gap_s apart
    assert len({tokens[2], tokens[3], tokens[4]}) == 3  # another field, then a pause


def test_settings_round_trip(qtbot, tmp_path, monkeypatch):
    from PySide6.QtCore import QSettings

    QSettings.setPath(QSettings.Format.NativeFormat, QSettings.Scope.UserScope, str(tmp_path))
    s = AppSettings.load("VDubTest", "settings-test")
    assert s.autosave_s == 60 and s.recent_projects == []
    s.autosave_s = 5
    s.add_recent("/a.vdub")
    s.add_recent("/b.vdub")
    s.add_recent("/a.vdub")
    s.window_state = b"\x00\x01state"
    s.save()
    t = AppSettings.load("VDubTest", "settings-test")
    assert t.autosave_s == 5 and t.recent_projects == ["/a.vdub", "/b.vdub"] and t.window_state == b"\x00\x01state"


def test_cv2_plugin_path_is_removed():
    env = {"QT_QPA_PLATFORM_PLUGIN_PATH": "/venv/lib/python3.11/site-packages/cv2/qt/plugins"}
    assert qt_plugin_hygiene(env).endswith("plugins") and "QT_QPA_PLATFORM_PLUGIN_PATH" not in env
    env = {"QT_QPA_PLATFORM_PLUGIN_PATH": "/opt/qt6/plugins"}
    assert qt_plugin_hygiene(env) is None and env


def test_background_edits_apply_in_order_and_merge(qtbot, session):
    ctl = EditController(session.document, session=session, background=True)
    failed, frames = [], []
    ctl.edit_failed.connect(failed.append)
    ctl.frames_changed.connect(lambda a, b: frames.append((a, b)))
    for t in (0.84, 0.88, 0.92):
        ctl.push(MoveBoundaryCommand("a", "end", t))
    ctl.push(MoveBoundaryCommand("a", "end", 0.1))          # refused when applied
    ctl.push(SetGainCommand("jawOpen", 1.3))
    assert ctl.busy
    # the model changed at once (GUI thread); only the motion updates wait for the worker
    assert session.document.event("a").end == 0.92 and session.document.gains == {"jawOpen": 1.3}
    assert failed and "after its start" in failed[0] and ctl.stack.count() == 4
    ctl.wait()
    assert not ctl.busy
    # the refreshes still waiting merged into one: fewer motion updates than edits, all frames covered
    assert 1 <= len(frames) < 4 and len(session.invalidated) == len(frames)
    assert min(a for a, _ in frames) == 0 and max(b for _, b in frames) == 75
    for _ in range(4):
        ctl.stack.undo()
    ctl.wait()
    assert session.document.event("a").end == 0.8 and session.document.gains == {}


def test_views_hear_only_the_aspects_an_edit_changed(qtbot, session):
    """The controller raises one signal per changed aspect (no routing on command class names)."""
    from vdub_studio.core.commands import (Aspect, SetConsentCommand, SetFaceChoiceCommand, SetParamCommand,
                                           SetTeethFrameCommand)

    ctl = EditController(session.document, session=session)
    heard: list[str] = []
    for name in ("events_changed", "params_changed", "curves_changed", "faces_changed", "teeth_changed",
                 "consent_changed"):
        getattr(ctl, name).connect(lambda n=name: heard.append(n))
    changes = []
    ctl.changed.connect(changes.append)
    for cmd, want in ((MoveBoundaryCommand("a", "end", 0.9), "events_changed"),
                      (SetGainCommand("jawOpen", 1.3), "curves_changed"),
                      (SetParamCommand("interior_mode", "proxies"), "params_changed"),
                      (SetFaceChoiceCommand("target", 1), "faces_changed"),
                      (SetTeethFrameCommand(12), "teeth_changed"),
                      (SetConsentCommand(()), "consent_changed")):
        heard.clear()
        assert ctl.push(cmd)
        assert heard == [want], (cmd, heard)
    assert [sorted(a.value for a in c.aspects) for c in changes] == [
        ["events"], ["curves"], ["params"], ["faces"], ["teeth"], ["consent"]]
    # a render-only parameter re-renders without a motion update; a teeth frame rebuilds the teeth
    assert session.interior_dropped == 1 and changes[4].aspects == {Aspect.TEETH}
    heard.clear()
    ctl.stack.undo()                       # undo raises the same aspect
    assert heard == ["consent_changed"]
