"""The editor on an audio-driven project (a dub stem, no dubber clip): analyse, review, edit, undo."""

from __future__ import annotations

import numpy as np
import pytest
from PySide6.QtCore import QThreadPool

from vdub_studio.core.commands import DeleteEventCommand, SetGainCommand
from vdub_studio.core.project import Project
from vdub_studio.gui.main_window import MainWindow
from vdub_studio.gui.settings import AppSettings

pytestmark = [pytest.mark.gui, pytest.mark.integration]


def test_audio_driven_project_analyses_renders_and_edits(qtbot, testdata, tmp_path):
    from vdub_studio.bench.audio_driven import write_stem

    v = testdata / "video"
    stem = write_stem(v / "grid_pwij3p.mpg", tmp_path / "stem.wav")
    proj = Project.create(tmp_path / "audio.vdub", v / "grid_bbaf2n.mpg", None, dub_audio=stem,
                          script="place white in j three please", target_script="bin blue at f two now")
    win = MainWindow(AppSettings(organisation="VDubTest", application="audio-tests", audio_enabled=False),
                     synchronous=True)
    win.confirm_discard = lambda: True
    qtbot.addWidget(win)
    win.resize(1400, 900)
    win.show()
    qtbot.waitExposed(win)
    try:
        assert win.open_project(proj.folder, recover=False), win.errors
        session = win.session
        job = win.analyse()
        qtbot.waitUntil(lambda: job.state != "running", timeout=600000)
        assert job.state == "done", job.error
        assert len(session.project.events) == 2                     # the /p/ of "place" and "please"
        assert session.analysed and session.motion.driving is not None
        assert not session.source_frame("dubber", 5).any()           # no dubber picture: black
        before = np.array(session.composite_frame(42), copy=True)
        speaking = np.array(session.composite_frame(30), copy=True)     # "j" of the dub: the mouth is open
        assert not np.array_equal(before, session.source_frame("target", 42))
        win.controller.push(SetGainCommand("jawOpen", 2.0))              # the gains act on the audio-driven curves
        qtbot.waitUntil(lambda: not np.array_equal(session.composite_frame(30), speaking), timeout=60000)
        win.controller.push(DeleteEventCommand(session.project.events[1].id))
        assert len(session.project.events) == 1
        win.undo_action.trigger()
        win.undo_action.trigger()
        assert len(session.project.events) == 2
        qtbot.waitUntil(lambda: np.array_equal(session.composite_frame(42), before)
                        and np.array_equal(session.composite_frame(30), speaking), timeout=60000)
    finally:
        win.close()
        QThreadPool.globalInstance().waitForDone(10000)


@pytest.mark.slow
def test_switching_the_motion_source_re_detects_the_lip_events(qtbot, testdata, tmp_path):
    """Without a dub script the video-driven closures come from the dubber's lips, the audio-driven ones from
    the stem's recognised and acoustically confirmed stops: a switch of source detects the other source's."""
    from vdub_studio.bench.audio_driven import write_stem
    from vdub_studio.core.commands import SetParamCommand
    from vdub_studio.core.project import MethodParams

    v = testdata / "video"
    stem = write_stem(v / "grid_pwij3p.mpg", tmp_path / "stem.wav")
    proj = Project.create(tmp_path / "both.vdub", v / "grid_bbaf2n.mpg", v / "grid_pwij3p.mpg", dub_audio=stem,
                          target_script="bin blue at f two now", params=MethodParams(dubber_offset_s=0.0))
    win = MainWindow(AppSettings(organisation="VDubTest", application="audio-tests", audio_enabled=False),
                     synchronous=True)
    win.confirm_discard = lambda: True
    qtbot.addWidget(win)
    win.show()
    qtbot.waitExposed(win)

    def analysed_sources():
        job = win._analysis_job
        qtbot.waitUntil(lambda: job is not None and job.state != "running", timeout=600000)
        assert job.state == "done", job.error
        return {e.source.value for e in win.session.project.events}

    try:
        assert win.open_project(proj.folder, recover=False), win.errors
        win.analyse()
        assert analysed_sources() == {"visual"}
        win.controller.push(SetParamCommand("motion_source", "audio"))
        assert win.session.project.params.motion_source == "audio"
        assert analysed_sources() == {"recognition"}
        assert win.session.motion.driving is not None
        win.undo_action.trigger()                     # the detections: the video-driven events come back
        win.undo_action.trigger()                     # the switch itself: detected again for the video source
        assert win.session.project.params.motion_source == "video"
        assert analysed_sources() == {"visual"}
    finally:
        win.close()
        QThreadPool.globalInstance().waitForDone(10000)
