"""Face picking on a synthetic two-face target: numbered boxes, a click stores the choice and re-analyses."""

from __future__ import annotations

import numpy as np
import pytest
from PySide6.QtCore import QThreadPool, Qt

from vdub_studio.core.commands import Aspect, SetFaceChoiceCommand
from vdub_studio.gui.face_picker import FacePicker, chosen_index
from vdub_studio.gui.main_window import MainWindow
from vdub_studio.gui.settings import AppSettings

from conftest import FakeSession
from test_main_window import project_dir  # noqa: F401 - fixture


def _first_frame(path):
    from vdub_studio.media import VideoReader

    with VideoReader(path) as r:
        return np.asarray(r.frame(0))


@pytest.fixture
def two_faces(testdata):
    """Two real GRID speakers side by side (720x288), as the capture integration tests build them."""
    from tests.conftest import require

    a = _first_frame(require(testdata / "video" / "grid_bbaf2n.mpg"))
    b = _first_frame(require(testdata / "video" / "grid_pwij3p.mpg"))
    return np.ascontiguousarray(np.hstack([a, b]))


def test_choice_command_and_box_lookup(session):
    boxes = np.float32([[10, 10, 50, 60], [100, 10, 150, 60]])
    assert chosen_index(None, boxes) is None and chosen_index(1, boxes) == 1 and chosen_index(5, boxes) is None
    assert chosen_index([120, 30], boxes) == 1
    cmd = SetFaceChoiceCommand("target", 1)
    change = cmd.do(session.document)
    assert not len(change.frames) and change.aspects == {Aspect.FACES} and session.project.target_face == 1
    cmd.undo(session.document)
    assert session.project.target_face is None
    with pytest.raises(ValueError, match="role"):
        SetFaceChoiceCommand("actor", 0)


@pytest.mark.integration
def test_pick_the_right_face_of_two(qtbot, project_dir, two_faces):
    frame = two_faces

    class TwoFaceSession(FakeSession):
        def clip_frame(self, role: str, k: int) -> np.ndarray:
            return frame if role == "target" else super().clip_frame(role, k)

        def source_frame(self, role: str, t: int, *, doc=None) -> np.ndarray:
            return frame if role == "target" else super().source_frame(role, t, doc=doc)

    sessions = []
    win = MainWindow(AppSettings(organisation="VDubTest", application="gui-tests", audio_enabled=False,
                                 jobs_in_process=False),
                     session_factory=lambda p: sessions.append(TwoFaceSession(p)) or sessions[-1],
                     synchronous=True)
    win.confirm_discard = lambda: True
    qtbot.addWidget(win)
    win.show()
    qtbot.waitExposed(win)
    assert win.open_project(project_dir, recover=False)
    pf = win.preflight
    qtbot.waitUntil(lambda: "target" in pf.pickers, timeout=60000)     # the real find_faces, in a worker
    assert "dubber" not in pf.pickers                                   # the dubber clip shows no face
    picker = pf.pickers["target"]
    assert isinstance(picker, FacePicker) and len(picker.boxes) == 2
    left, right = picker.boxes
    assert left[2] <= 360 <= right[0]                                   # numbered left to right
    assert "not chosen" in pf.face_labels["target"].text()
    win.docks["Pre-flight"].raise_()
    qtbot.waitUntil(lambda: picker.isVisible() and picker.width() > 50)
    # the editor clicks the right-hand face
    cx, cy = (right[0] + right[2]) / 2, (right[1] + right[3]) / 2
    qtbot.mouseClick(picker, Qt.MouseButton.LeftButton, pos=picker.widget_point(cx, cy).toPoint())
    session = sessions[-1]
    assert session.project.target_face == 1 and picker.chosen == 1
    assert "face 2" in pf.face_labels["target"].text()
    assert win.controller.stack.count() == 1 and win.isWindowModified()
    job = win._analysis_job                                              # the choice re-analyses
    assert job is not None
    qtbot.waitUntil(lambda: job.state != "running", timeout=30000)
    assert job.state == "done" and session.analyse_calls == 1
    win.save()
    from vdub_studio.core.project import Project

    assert Project.load(project_dir).target_face == 1          # the choice is kept
    win.undo_action.trigger()
    assert session.project.target_face is None and picker.chosen is None
    qtbot.waitUntil(lambda: win._analysis_job.state != "running", timeout=30000)
    win.close()
    QThreadPool.globalInstance().waitForDone(10000)


def test_only_clips_that_may_show_several_faces_are_searched(session):
    from types import SimpleNamespace

    from vdub_studio.gui.face_picker import roles_to_scan

    assert roles_to_scan(session) == ("target", "dubber")                 # nothing tracked yet
    session.target_track = SimpleNamespace(face_count=np.ones(75, np.int32))
    session.dubber_track = SimpleNamespace(face_count=np.r_[np.ones(70), np.full(5, 2)].astype(np.int32))
    assert roles_to_scan(session) == ("dubber",)
