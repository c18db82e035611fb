"""New project: the form checks the files before it closes, and the analysis starts by itself with progress."""

from __future__ import annotations

from vdub_studio.core.errors import MediaError
from vdub_studio.gui.dialogs import NewProjectDialog

from tests.clips import write_clip
from windows import close_window, fake_window


def test_a_bad_file_is_said_in_the_form_and_nothing_is_written(qtbot, tmp_path):
    readme = tmp_path / "README.md"
    readme.write_text("# notes\\n\\nnot a video\\n")
    write_clip(tmp_path / "dubber.mov")
    (tmp_path / "dub.wav").write_bytes(b"RIFF....not audio")
    dlg = NewProjectDialog()
    qtbot.addWidget(dlg)
    dlg.fields["target"].setText(str(readme))
    dlg.fields["dubber"].setText(str(tmp_path / "dubber.mov"))
    dlg.fields["folder"].setText(str(tmp_path / "shot.vdub"))
    dlg.script.setPlainText("place white in j three please")
    dlg.accept()
    assert dlg.result() == 0 and "README.md" in dlg.error.text() and "media" in dlg.error.text()
    assert dlg.fields["target"].text() == str(readme)            # what was typed stays
    assert dlg.script.toPlainText() == "place white in j three please"
    assert not (tmp_path / "shot.vdub").exists()
    dlg.fields["target"].setText(str(tmp_path / "dubber.mov"))
    dlg.fields["audio"].setText(str(tmp_path / "dub.wav"))
    dlg.accept()
    assert dlg.result() == 0 and "dub audio" in dlg.error.text().lower()
    dlg.fields["audio"].setText(str(tmp_path / "dubber.mov"))     # a clip without sound
    dlg.accept()
    assert dlg.result() == 0 and "audio" in dlg.error.text().lower()
    dlg.fields["audio"].setText("")
    dlg.fields["folder"].setText(str(tmp_path / "nowhere" / "shot.vdub"))
    dlg.accept()
    assert dlg.result() == 0 and "does not exist" in dlg.error.text()
    dlg.fields["folder"].setText(str(tmp_path / "shot.vdub"))
    dlg.accept()
    assert dlg.result() == 1
    assert not (tmp_path / "shot.vdub").exists()                 # the dialog itself writes nothing


def test_a_project_that_cannot_open_is_not_left_behind(qtbot, tmp_path):
    win = fake_window(qtbot)

    def refuse(project):
        raise MediaError(f"{project.target.path} is not a media file FFmpeg can read.")

    win.session_factory = refuse
    for clip in ("t.mp4", "d.mp4"):
        (tmp_path / clip).write_bytes(b"x")
    assert not win.create_project(tmp_path / "bad.vdub", tmp_path / "t.mp4", tmp_path / "d.mp4")
    assert not (tmp_path / "bad.vdub").exists()
    assert win.errors and "not a media file" in win.errors[-1]
    assert (tmp_path / "t.mp4").read_bytes() == b"x"              # the user's files are untouched
    close_window(win)


def test_analysis_starts_by_itself_with_progress(qtbot, tmp_path):
    win = fake_window(qtbot, analyse_on_create=True)
    for clip in ("t.mp4", "d.mp4"):
        (tmp_path / clip).write_bytes(b"x")
    assert win.create_project(tmp_path / "new.vdub", tmp_path / "t.mp4", tmp_path / "d.mp4")
    job = win._analysis_job
    assert job is not None and job.state == "running"
    assert win.progress_bar.isVisible()
    assert win.timeline.busy_label.isVisible() and win.timeline.busy_label.text().startswith("analysing...")
    qtbot.waitUntil(lambda: win.progress_bar.value() > 0, timeout=5000)
    assert "%" in win.timeline.busy_label.text()
    qtbot.waitUntil(lambda: job.state != "running", timeout=15000)
    assert job.state == "done" and win.session.analyse_calls == 1
    assert not win.progress_bar.isVisible() and not win.timeline.busy_label.isVisible()
    close_window(win)
