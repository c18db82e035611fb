"""Main windows over in-memory sessions, for the GUI tests that act on the whole window."""

from __future__ import annotations

from pathlib import Path

from PySide6.QtCore import QThreadPool

from vdub_studio.core.project import Project
from vdub_studio.gui.main_window import MainWindow
from vdub_studio.gui.settings import AppSettings

from conftest import FakeSession


def media_project(tmp_path: Path, name: str) -> Path:
    """A new project folder ``name`` over two tiny stand-in clips in ``tmp_path``."""
    for clip in ("target.mp4", "dubber.mp4"):
        if not (tmp_path / clip).exists():
            (tmp_path / clip).write_bytes(clip.encode())
    return Project.create(tmp_path / name, tmp_path / "target.mp4", tmp_path / "dubber.mp4").folder


def fake_window(qtbot, *, synchronous: bool = True, discard: bool = True, analyse_on_create: bool = False) -> MainWindow:
    """A shown window whose sessions are :class:`FakeSession` (kept in ``win.sessions``).

    ``discard`` answers the save-or-discard prompt with Discard (tests replace it to check it).
    """
    sessions: list[FakeSession] = []
    win = MainWindow(AppSettings(organisation="VDubTest", application="gui-tests", audio_enabled=False,
                                 jobs_in_process=False, analyse_on_create=analyse_on_create),
                     session_factory=lambda p: sessions.append(FakeSession(p)) or sessions[-1],
                     synchronous=synchronous)
    win.sessions = sessions
    if discard:
        win.confirm_discard = lambda: True
    qtbot.addWidget(win)
    win.show()
    qtbot.waitExposed(win)
    return win


def close_window(win: MainWindow) -> None:
    """Close without prompts and wait for every worker (the tests' thread check follows)."""
    win.confirm_discard = lambda: True
    win.confirm_stop_jobs = lambda jobs: True
    win.close()
    QThreadPool.globalInstance().waitForDone(10000)
