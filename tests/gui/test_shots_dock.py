"""The Shots dock on a real reel made by ``reel new`` from the shared clips (tests/integration/test_reel_real.py).

The reel: five shots joined with hard cuts (GRID speaker A, the HDTF speaker,
two GRID speakers side by side, a wall, a face with no dub speech); the last two
are skipped. Each test works on its own copy. The window uses the real session;
a batch from the dock runs on a local Ray runtime it starts and stops itself, and
the finaliser of :func:`no_ray_left` kills (and fails on) any process it left.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import time
from pathlib import Path

import pytest
from PySide6.QtCore import QItemSelectionModel, Qt

from tests.integration.test_reel_real import _cmdline, _descendants, made, material  # noqa: F401 (fixtures)
from vdub_studio.core.commands import AddEventCommand
from vdub_studio.core.events import LipEvent
from vdub_studio.core.project import Project
from vdub_studio.core.reel import REEL_FILE, Reel, ShotStatus
from vdub_studio.gui.main_window import MainWindow
from vdub_studio.gui.shots_panel import COLUMNS
from vdub_studio.gui.settings import AppSettings

from windows import close_window

pytestmark = [pytest.mark.integration, pytest.mark.slow]   # the reel is made once per module (about 20 s)
CTRL = Qt.KeyboardModifier.ControlModifier


@pytest.fixture
def reel_copy(made, tmp_path):  # noqa: F811 (the imported fixture)
    """A copy beside the reel (its shot projects reach the stem and the takes by relative paths)."""
    folder = made[0].parent / f"dock-{tmp_path.name}.vdubreel"
    shutil.copytree(made[0], folder)
    yield folder
    shutil.rmtree(folder, ignore_errors=True)


def real_window(qtbot, *, synchronous: bool = True) -> MainWindow:
    win = MainWindow(AppSettings(organisation="VDubTest", application="gui-tests", audio_enabled=False,
                                 jobs_in_process=False, analyse_on_create=False, reel_workers=2),
                     synchronous=synchronous)
    win.face_finder = lambda rgb: []       # the face scan of the open shot is not what these tests look at
    win.ask_relink = lambda role, problem: pytest.fail(f"the {role} of a shot is missing: {problem}")
    qtbot.addWidget(win)
    win.resize(1280, 720)
    win.show()
    qtbot.waitExposed(win)
    win.activateWindow()                   # window shortcuts need the active window
    qtbot.waitUntil(win.isActiveWindow)
    return win


def press(qtbot, win, key, modifiers=Qt.KeyboardModifier.NoModifier) -> None:
    """A key pressed while the picture has the focus (window shortcuts work anywhere but in a text field)."""
    win.review.setFocus()
    qtbot.keyClick(win.review, key, modifiers)


def _doc(folder: Path) -> dict:
    return json.loads((folder / REEL_FILE).read_text())


def test_the_dock_lists_the_shots_filters_them_and_the_timeline_shows_the_shot_on_the_reel(qtbot, reel_copy):
    win = real_window(qtbot)
    try:
        assert win.open_project(reel_copy)          # a reel folder opens in the dock, with its first shot
        panel = win.reel.panel
        assert win.docks["Shots"].isVisible()
        model = panel.model
        rows = [(model.index(r, 1).data(), model.index(r, 2).data()) for r in range(model.rowCount())]
        assert rows == [("shot_01", "pending"), ("shot_02", "pending"), ("shot_03", "pending"),
                        ("shot_04", "skipped: no face in the shot"),
                        ("shot_05", "skipped: no dub speech in its range (0.00 s of \u2026")]
        assert model.index(4, 2).data(Qt.ItemDataRole.ToolTipRole).endswith("(0.00 s of speech in the stem)")
        assert model.index(1, 3).data() == "00:00:03:00" and model.index(1, 4).data() == "00:00:07:00"
        assert "auto" in model.index(2, 5).data()                 # the speaking face of the two, chosen
        # nothing awaits review yet: the first shot opens
        assert win.session.project.folder == reel_copy / "shots" / "shot_01.vdub" and win.reel.current == "shot_01"
        # thumbnails: each from its shot's middle, cached in the reel's own cache folder
        qtbot.waitUntil(lambda: len(model.thumbnails) == 5, timeout=30000)
        assert all(not p.isNull() and p.width() == 64 for p in model.thumbnails.values())
        cached = sorted(p.name.split(".")[0] for p in (reel_copy / "cache" / "thumbnails").iterdir())
        assert cached == [f"shot_0{i}" for i in range(1, 6)]
        # the filter
        panel.filter.setCurrentIndex(panel.filter.findData("skipped"))
        assert panel.visible_shots() == ["shot_04", "shot_05"] and panel.filter.currentText() == "skipped (2)"
        panel.set_filter("pending")
        assert panel.visible_shots() == ["shot_01", "shot_02", "shot_03"]
        panel.set_filter("approved")
        assert panel.visible_shots() == []
        panel.set_filter("all")
        # Enter on a row opens its shot; the timeline shows where it sits on the reel
        panel.select_shot("shot_02")
        panel.table.setFocus()
        qtbot.keyClick(panel.table, Qt.Key.Key_Return)
        assert win.session.project.folder.name == "shot_02.vdub" and win.reel.current == "shot_02"
        labels = [m.label for m, _lines, _label in win.timeline.shot_mark_items]
        assert labels == ["shot_02 in 00:00:03:00", "out 00:00:07:00"]
        assert win.model.tc_start == 75 and win.frame_label.text().startswith("00:00:03:00")
        assert model.index(1, 1).data(Qt.ItemDataRole.FontRole).bold()     # the open shot's row
    finally:
        close_window(win)


def test_approve_and_next_writes_reel_json_and_opens_the_next_shot_to_review(qtbot, reel_copy):
    reel = Reel.load(reel_copy)
    reel.commit_shot("shot_01", status=ShotStatus.NEEDS_REVIEW, error="")
    reel.commit_shot("shot_02", status=ShotStatus.ANALYSED)
    win = real_window(qtbot)
    asked: list[str] = []
    try:
        assert win.open_project(reel_copy)
        assert win.reel.current == "shot_01"                       # the first shot that needs review
        rows = {r for _menu, r, _keys in win.shortcut_rows()}
        assert {"Approve and next shot", "Send back to review", "Next shot", "Previous shot"} <= rows
        # an unsaved edit: the editor asks, as when any project closes; Cancel keeps everything
        win.controller.push(AddEventCommand(LipEvent(0.4, 0.48, id="mine")))
        win.confirm_discard = lambda: asked.append("cancel") and False
        before = _doc(reel_copy)
        press(qtbot, win, Qt.Key.Key_Return, CTRL)
        assert asked == ["cancel"] and win.reel.current == "shot_01" and _doc(reel_copy) == before
        # Save: the edit is saved in the shot project, the shot approved, the next one opened
        win.confirm_discard = lambda: asked.append("save") or win.save()
        press(qtbot, win, Qt.Key.Key_Return, CTRL)
        after = _doc(reel_copy)
        before["shots"][0]["status"] = "approved"
        assert after == before                                      # only that shot's status changed
        saved = Project.load(reel_copy / "shots" / "shot_01.vdub", check_media=False)
        assert "mine" in {e.id for e in saved.events}               # the edit was not lost
        assert win.session.project.folder.name == "shot_02.vdub" and win.reel.current == "shot_02"
        # back to review, then approved; nothing else needs review: the shot stays open
        press(qtbot, win, Qt.Key.Key_Return, CTRL | Qt.KeyboardModifier.ShiftModifier)
        assert Reel.load(reel_copy).shot("shot_02").status is ShotStatus.NEEDS_REVIEW
        assert win.reel.panel.model.index(1, 2).data() == "needs review"
        win.reel.panel.set_filter("needs review")
        assert win.reel.panel.visible_shots() == ["shot_02"]
        press(qtbot, win, Qt.Key.Key_Return, CTRL)
        assert Reel.load(reel_copy).shot("shot_02").status is ShotStatus.APPROVED
        assert win.reel.current == "shot_02" and "no other shot needs review" in win.statusBar().currentMessage()
        assert win.reel.panel.visible_shots() == []
        # a pending shot cannot be approved: said, nothing written
        press(qtbot, win, Qt.Key.Key_PageDown)
        assert win.reel.current == "shot_03"
        before = _doc(reel_copy)
        press(qtbot, win, Qt.Key.Key_Return, CTRL)
        assert "not analysed yet" in win.statusBar().currentMessage() and _doc(reel_copy) == before
        assert asked == ["cancel", "save"]
        # a note typed in the dock is saved in reel.json, that shot's notes only
        win.reel.panel.set_filter("all")
        win.reel.panel.model.setData(win.reel.panel.model.index(3, COLUMNS.index("Notes")), "mouth soft at 00:00:02")
        before["shots"][3]["notes"] = "mouth soft at 00:00:02"
        assert _doc(reel_copy) == before
        assert win.reel.panel.model.index(3, COLUMNS.index("Notes")).data() == "mouth soft at 00:00:02"
    finally:
        close_window(win)


def _started_since(before: set[int]) -> set[int]:
    """Processes below this one that were not there before, but for multiprocessing's resource tracker.

    The tracker is started once, with the first spawned child of the process
    (the editor's jobs spawn theirs too), and ends with the process itself.
    """
    return {p for p in _descendants() - before if "multiprocessing.resource_tracker" not in _cmdline(p)}


@pytest.fixture
def no_ray_left():
    """Every process a test starts below this one (a batch's child, its Ray runtime) must be gone when it ends."""
    before = _descendants()
    yield
    deadline = time.monotonic() + 30
    left = _started_since(before)
    while left and time.monotonic() < deadline:
        time.sleep(0.5)
        left = _started_since(before)
    named = {pid: _cmdline(pid) for pid in left}
    for pid in left:
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    assert not named, f"the batch left processes running: {named}"


def test_a_batch_from_the_dock_updates_its_rows_and_cancel_ends_it(qtbot, reel_copy, no_ray_left):
    win = real_window(qtbot, synchronous=False)
    try:
        assert win.open_project(reel_copy)
        panel = win.reel.panel
        (reel_copy / "shots" / "shot_02.vdub" / "project.json").write_text("{damaged")   # this shot will fail
        seen_progress = []
        panel.model.dataChanged.connect(lambda *_: seen_progress.append(dict(panel.model.progress)))
        # the analysis of two shots, from the dock's "Analyse selected shots", on Ray: one fails, one is analysed
        panel.set_filter("pending")
        panel.table.selectionModel().clearSelection()
        panel.select_shot("shot_01")
        panel.table.selectionModel().select(panel.proxy.index(1, 0), QItemSelectionModel.SelectionFlag.Select
                                            | QItemSelectionModel.SelectionFlag.Rows)
        assert panel.selected_shots() == ["shot_01", "shot_02"]
        next(a for a in panel.analyse_button.menu().actions() if "selected" in a.text()).trigger()
        job = win.reel.batch
        assert job is not None and job.name == "reel analyse" and job in win.jobs.jobs
        assert not panel.analyse_button.isEnabled() and panel.cancel_button.isEnabled()
        qtbot.waitUntil(lambda: job.state != "running", timeout=300000)
        assert job.state == "done", job.error
        kinds = [(s, k) for s, k, _f, _m in win.reel.events if s == "shot_01"]
        assert ("shot_01", "started") in kinds and ("shot_01", "progress") in kinds and kinds[-1] == ("shot_01", "done")
        assert any("shot_01" in p and 0 < p["shot_01"][0] < 1 for p in seen_progress)   # the row showed progress
        assert any(s == "" and f == 1.0 for s, _k, f, _m in win.reel.events)           # and the reel's
        status = Reel.load(reel_copy).shot("shot_01").status
        assert status in (ShotStatus.ANALYSED, ShotStatus.NEEDS_REVIEW)
        assert panel.model.index(0, 2).data() == status.value and not panel.model.progress
        failed = Reel.load(reel_copy).shot("shot_02")
        assert failed.status is ShotStatus.NEEDS_REVIEW and "damaged" in failed.error      # its row says why
        assert panel.model.index(1, 2).data().startswith("needs review: ") and "damaged" in \
            panel.model.index(1, 2).data(Qt.ItemDataRole.ToolTipRole)
        assert ("shot_02", "failed") in [(s, k) for s, k, _f, _m in win.reel.events]
        qtbot.waitUntil(lambda: win.session is not None and win.session.analysed, timeout=30000)   # reopened
        # a third shot, cancelled once it runs on a worker: the job ends, the runtime goes, nothing is recorded
        before, before_batch = _doc(reel_copy), _descendants()
        job = win.reel.start_batch("analyse", ["shot_03"])
        qtbot.waitUntil(lambda: "shot_03" in panel.model.progress and panel.model.progress["shot_03"][0] > 0,
                        timeout=180000)
        t0 = time.monotonic()
        qtbot.mouseClick(panel.cancel_button, Qt.MouseButton.LeftButton)
        qtbot.waitUntil(lambda: job.state != "running", timeout=60000)
        assert job.state == "cancelled" and time.monotonic() - t0 < 60
        deadline = time.monotonic() + 20
        while _started_since(before_batch) and time.monotonic() < deadline:   # the child and its runtime end
            time.sleep(0.2)
        assert not _started_since(before_batch), {p: _cmdline(p) for p in _started_since(before_batch)}
        assert not panel.model.progress and panel.analyse_button.isEnabled()
        assert _doc(reel_copy) == before
    finally:
        close_window(win)
