"""Opening, re-analysing and discarding as an editor does: nothing unsaved is dropped or written behind
the user's back."""

from __future__ import annotations

import pytest

from vdub_studio.core.commands import DeleteEventCommand
from vdub_studio.core.project import Project
from vdub_studio.gui.main_window import MainWindow
from vdub_studio.gui.settings import AppSettings

from windows import close_window, fake_window, media_project


def test_opening_another_project_asks_about_unsaved_edits(qtbot, tmp_path):
    first, second = media_project(tmp_path, "a.vdub"), media_project(tmp_path, "b.vdub")
    win = fake_window(qtbot, discard=False)
    asked = []
    win.confirm_discard = lambda: asked.append(1) or False      # the editor presses Cancel
    assert win.open_project(first, recover=False)
    assert not asked                                             # nothing was open: nothing to ask
    from vdub_studio.core.commands import AddEventCommand
    from vdub_studio.core.events import LipEvent

    win.controller.push(AddEventCommand(LipEvent(0.2, 0.3)))
    assert win.isWindowModified()
    assert not win.open_project(second, recover=False)          # cancelled: the edit stays open
    assert asked == [1] and win.session.project.folder == first and len(win.session.project.events) == 1
    assert not win.create_project(tmp_path / "c.vdub", tmp_path / "target.mp4", tmp_path / "dubber.mp4")
    assert not (tmp_path / "c.vdub").exists() and len(asked) == 2
    win.confirm_discard = lambda: asked.append(2) or True        # now Discard
    assert win.open_project(second, recover=False)
    assert win.session.project.folder == second and asked[-1] == 2
    close_window(win)


def test_one_analysis_at_a_time(qtbot, tmp_path):
    win = fake_window(qtbot)
    assert win.open_project(media_project(tmp_path, "a.vdub"), recover=False)
    job = win.analyse()
    assert win.analyse() is job                                  # Ctrl+R pressed twice: still one job
    assert len(win.jobs.running()) == 1
    qtbot.waitUntil(lambda: job.state != "running", timeout=30000)
    assert job.state == "done" and win.session.analyse_calls == 1
    job = win.analyse()
    again = win.analyse(restart=True)                            # e.g. the face choice changed
    assert again is job
    qtbot.waitUntil(lambda: win._analysis_job is not job and win._analysis_job.state == "done", timeout=30000)
    assert job.state == "cancelled"
    close_window(win)


@pytest.mark.integration
@pytest.mark.slow
def test_reanalysis_neither_saves_nor_resurrects_deleted_events(qtbot, testdata, tmp_path):
    v = testdata / "video"
    proj = Project.create(tmp_path / "grid.vdub", v / "grid_bbaf2n.mpg", v / "grid_pwij3p.mpg",
                          script="place white in j three please")
    on_disk = (proj.folder / "project.json").read_bytes()
    win = MainWindow(AppSettings(organisation="VDubTest", application="grid-tests", audio_enabled=False),
                     synchronous=True)
    win.confirm_discard = lambda: True
    qtbot.addWidget(win)
    win.show()
    qtbot.waitExposed(win)
    assert win.open_project(proj.folder, recover=False), win.errors
    session = win.session
    job = win.analyse()
    qtbot.waitUntil(lambda: job.state != "running", timeout=600000)
    assert job.state == "done", job.error
    detected = list(session.project.events)
    assert len(detected) >= 2                                   # the /p/ of "place" and "please"
    assert win.controller.stack.count() == 1 and win.isWindowModified()   # one undoable step
    assert (proj.folder / "project.json").read_bytes() == on_disk        # nothing written behind the user
    # the editor deletes the first closure; a re-analysis must not bring it back
    gone = detected[0]
    win.controller.push(DeleteEventCommand(gone.id))
    job = win.analyse()
    qtbot.waitUntil(lambda: job.state != "running", timeout=600000)
    assert job.state == "done", job.error
    assert not any(e.start < gone.end and gone.start < e.end for e in session.project.events)
    assert [e.id for e in session.project.events] == [e.id for e in detected[1:]]   # the rest unchanged
    assert win.controller.stack.count() == 2                    # the unchanged detection added no step
    assert (proj.folder / "project.json").read_bytes() == on_disk
    win.undo_action.trigger()                                   # undo the delete
    assert [e.id for e in session.project.events] == [e.id for e in detected]
    win.undo_action.trigger()                                   # undo the detection itself
    assert session.project.events == ()
    close_window(win)


def test_changing_the_dubber_offset_re_detects_the_events(qtbot, tmp_path):
    win = fake_window(qtbot)
    assert win.open_project(media_project(tmp_path, "a.vdub"), recover=False)
    session = win.sessions[-1]
    session.analysed = True
    offset = win.inspector.widgets["dubber_offset_s"]
    offset.auto.setChecked(False)
    offset.spin.setValue(0.5)
    assert session.project.params.dubber_offset_s == 0.5
    job = win._analysis_job
    assert job is not None                                       # the closures follow the audio
    # the first change (auto off) started one; the second cancels it and runs again after it ended
    qtbot.waitUntil(lambda: session.analyse_calls >= 1 and win._analysis_job.state != "running", timeout=30000)
    assert session.analyse_calls == 1 and win._analysis_job.state == "done"
    close_window(win)
