"""The project's lifecycle in the window: open (with relinking and recovery), create, save, save as, autosave.

Why a controller of its own: these steps decide what of the user's work is
kept (a recovered autosave, edits not yet saved, a half-created folder), and
they read best in one place, apart from the views. Questions to the user go
through the window (``ask_recover``, ``ask_relink``, ``confirm_discard``), so
that tests can answer them.
"""

from __future__ import annotations

from pathlib import Path

from PySide6.QtWidgets import QMainWindow

from vdub_studio.core.errors import ProjectError, VdubError
from vdub_studio.core.project import Project
from vdub_studio.core.safety import CreatedPaths


class ProjectController:
    """Opens, creates and saves the window's project."""

    def __init__(self, win: QMainWindow) -> None:   # the editor's MainWindow (which imports this module)
        self.win = win
        self.recovered = False   #: the open project holds recovered work not saved yet

    @property
    def dirty(self) -> bool:
        """Unsaved edits exist (or recovered work has not been saved yet)."""
        c = self.win.controller
        return c is not None and (self.recovered or not c.stack.isClean())

    def load_relinking(self, folder: Path) -> Project:
        """Load a project, asking for every moved media file (the relinked project is saved)."""
        try:
            return Project.load(folder)
        except ProjectError:
            project = Project.load(folder, check_media=False)   # damaged files raise again here
        changed = False
        for role, ref, attr in (("target", project.target, "target"), ("dubber", project.dubber, "dubber"),
                                ("dub audio", project.dub_audio, "dub_audio")):
            problem = ref.problem(project.folder) if ref is not None else None
            if problem is None:
                continue
            new = self.win.ask_relink(role, problem)
            if new is None:
                raise ProjectError(f"project media problem: {role} {problem}")
            project.relink(attr, new)
            changed = True
        if changed:
            project.save()
        return project

    def may_close(self) -> bool:
        """Whether the open project may go: nothing unsaved, or the user chose Save or Discard."""
        return not self.dirty or self.win.confirm_discard()

    def open(self, folder: Path, *, recover: bool | None = None) -> bool:
        """Open ``folder``; offers recovery when an autosave is newer than the last save."""
        win = self.win
        if not self.may_close():
            return False
        try:
            project = self.load_relinking(Path(folder))
            if project.has_recovery() and (recover if recover is not None else win.ask_recover(project)):
                project = Project.load(folder, recover=True)
                self.recovered = True
            else:
                self.recovered = False
            session = win.session_factory(project)
        except VdubError as exc:
            win.report_error(str(exc))
            return False
        win.set_session(session)
        win.settings.add_recent(str(Path(folder).resolve()))
        win._rebuild_recent()
        win.project_opened.emit(str(folder))
        return True

    def create(self, folder: Path, target: Path, dubber: Path | None, *, dub_audio: Path | None = None,
               script: str | None = None) -> bool:
        """Create a new project folder and open it (after asking about unsaved edits)."""
        win = self.win
        if not self.may_close():
            return False
        folder = Path(folder)
        created = CreatedPaths()   # what this call creates, and only that, goes again on failure
        try:
            created.mkdir(folder)
            created.add_project_entries(folder)   # project.json, arrays/, cache/: this call's own
            Project.create(folder, target, dubber, dub_audio=dub_audio, script=script)
        except VdubError as exc:
            created.remove()
            win.report_error(str(exc))
            return False
        self.recovered = False
        if win.controller is not None:
            win.controller.stack.setClean()  # the user has just chosen: don't ask twice
        if not self.open(folder, recover=False):
            created.remove()   # a project that cannot open is not left behind
            return False
        created.forget()
        if win.settings.analyse_on_create:
            win.analyse()     # nothing to review before it: start it rather than wait for Ctrl+R
        return True

    def save(self) -> bool:
        """Write the project (atomically) and mark the stack clean."""
        win = self.win
        if win.session is None:
            return False
        win.controller.wait()
        try:
            win.session.save()
        except (OSError, VdubError) as exc:
            win.report_error(f"could not save {win.session.project.folder}: {exc}")
            return False
        self.recovered = False
        win.controller.stack.setClean()
        win._update_title()
        win.project_saved.emit(str(win.session.project.folder))
        return True

    def save_as(self, folder: Path) -> bool:
        """Save a copy under ``folder`` and continue editing it."""
        win = self.win
        if win.session is None:
            return False
        try:
            win.session.project.save_as(folder)
        except (OSError, VdubError) as exc:
            win.report_error(str(exc))
            return False
        win.controller.stack.setClean()
        return self.open(folder, recover=False)

    def autosave(self) -> bool:
        """Write ``autosave.json`` when there are unsaved edits."""
        win = self.win
        if win.session is None or not self.dirty:
            return False
        try:
            win.session.project.autosave()
        except (OSError, VdubError) as exc:
            win.statusBar().showMessage(f"autosave failed: {exc}", 6000)
            return False
        return True
