"""The suggested offset in the editor: shown with its confidence, applied only by its button, one undo step."""

from __future__ import annotations

import pytest

from vdub_studio.core.project import Project
from vdub_studio.gui.main_window import MainWindow
from vdub_studio.pipeline.preflight import timing_checks
from vdub_studio.gui.settings import AppSettings

from conftest import FakeSession


@pytest.fixture
def window(qtbot, tmp_path):
    (tmp_path / "target.mp4").write_bytes(b"target")
    (tmp_path / "dubber.mp4").write_bytes(b"dubber")
    folder = tmp_path / "shot.vdub"
    Project.create(folder, tmp_path / "target.mp4", tmp_path / "dubber.mp4").save()
    win = MainWindow(AppSettings(organisation="VDubTest", application="gui-tests", audio_enabled=False,
                                 jobs_in_process=False), session_factory=FakeSession, synchronous=True)
    win.confirm_discard = lambda: True
    qtbot.addWidget(win)
    win.show()
    qtbot.waitExposed(win)
    assert win.open_project(folder, recover=False)
    return win


def _analysed(win, suggested, confidence, note=""):
    win.session.summary = {
        "dubber_offset_s": 0.0, "dub_start_s": 0.0, "suggested_offset_s": suggested,
        "suggestion_confidence": confidence, "suggestion_note": note,
        "placement": "no dub stem: the dubber clip's audio is the dub and starts with the target"}
    win.inspector.refresh()


def test_confident_suggestion_is_applied_by_the_button_and_undone(qtbot, window):
    win = window
    _analysed(win, -0.3, 0.67)
    insp = win.inspector
    assert insp.suggestion_label.text() == "-0.300 s, confidence 0.67"
    assert win.session.project.params.dubber_offset_s is None          # shown, not applied
    assert insp.apply_suggestion.isEnabled()
    insp.apply_suggestion.click()
    assert win.session.project.params.dubber_offset_s == -0.3
    assert not insp.apply_suggestion.isEnabled()                        # already applied
    assert not insp.widgets["dubber_offset_s"].auto.isChecked()
    win.controller.stack.undo()
    assert win.session.project.params.dubber_offset_s is None and insp.apply_suggestion.isEnabled()


def test_low_confidence_suggestion_cannot_be_applied(qtbot, window):
    win = window
    _analysed(win, 0.4556, 0.11, "low confidence (below 0.5): not applied")
    insp = win.inspector
    assert insp.suggestion_label.text().endswith("(low)") and not insp.apply_suggestion.isEnabled()
    insp.apply_suggestion.click()
    assert win.session.project.params.dubber_offset_s is None


def test_preflight_shows_placement_and_suggestion():
    rows = {c.name: c for c in timing_checks({
        "dubber_offset_s": 0.400839, "placement": "the take's audio found in the stem", "placement_confidence": 0.98,
        "suggested_offset_s": None, "suggestion_note": "the dub stem is conformed to the picture: it is not moved"})}
    assert rows["dubber placement"].value == "+0.401 s (match 0.98): the take's audio found in the stem"
    assert rows["suggested offset"].value.startswith("the dub stem is conformed")
    rows = {c.name: c for c in timing_checks({"dubber_offset_s": 0.0, "suggested_offset_s": -0.3,
                                              "suggestion_confidence": 0.67})}
    assert rows["suggested offset"].level == "warn" and rows["suggested offset"].value.endswith("not applied")
    rows = {c.name: c for c in timing_checks({"dubber_offset_s": 0.0, "suggested_offset_s": 0.46,
                                              "suggestion_confidence": 0.11})}
    assert rows["suggested offset"].level == "ok" and "low" in rows["suggested offset"].value
    assert timing_checks(None)[0].value == "not analysed yet"
    rows = {c.name: c for c in timing_checks({"dubber_offset_s": 0.0, "target_cuts": [75]})}
    assert rows["target: cuts"].level == "bad" and rows["target: cuts"].value.startswith("at frame 75")
    rows = {c.name: c for c in timing_checks({"dubber_offset_s": 0.0, "target_cuts": []})}
    assert rows["target: cuts"].value == "none" and rows["target: cuts"].level == "ok"
