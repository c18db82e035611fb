"""The main window's face choice: scan the first frames, show pickers, re-analyse after a pick (a mixin).

A clip with several faces needs the editor to say which one to dub; the
choice is one undo step and re-runs the analysis.
"""

from __future__ import annotations

from vdub_studio.core.commands import SetFaceChoiceCommand
from vdub_studio.gui.face_picker import ROLES, roles_to_scan, scan_faces
from vdub_studio.gui.workers import background_worker


class FaceActions:
    """Face scanning and choosing; mixed into :class:`MainWindow`."""

    def _face_choices(self) -> dict:
        return {role: self.session.project.face(role) for role in ROLES}

    def scan_faces(self):
        """Find the faces in the first frames in a worker; show pickers where there are several."""
        session, finder = self.session, self.face_finder

        def done(result) -> None:
            if session is not self.session:
                return
            several = self.preflight.show_faces(result, self._face_choices())
            unchosen = [r for r in several if self._face_choices()[r] is None]
            if unchosen:
                self.docks["Pre-flight"].show()
                self.docks["Pre-flight"].raise_()
                self.statusBar().showMessage(
                    f"several faces in the {' and the '.join(unchosen)}: choose the one to dub in Pre-flight", 10000)

        roles = roles_to_scan(session)   # a clip tracked with one face needs no picker
        if not roles:
            return None
        worker = background_worker(scan_faces, session, finder, roles, _ignore_errors=True)
        worker.returned.connect(done)
        worker.errored.connect(lambda exc: self.statusBar().showMessage(f"face search failed: {exc}", 6000))
        worker.finished.connect(lambda: setattr(self, "_face_worker", None))
        self._face_worker = worker
        worker.start()
        return worker

    def choose_face(self, role: str, index: int) -> None:
        """Follow face ``index`` (from the left) of the ``role`` clip; one undo step, then re-analyse."""
        if self._face_choices().get(role) != index:
            self.controller.push(SetFaceChoiceCommand(role, int(index)))

    def _faces_changed(self) -> None:
        faces = self._face_choices()
        if faces == self._last_faces:
            return
        self._last_faces = faces
        self.preflight.set_choices(faces)
        self.analyse(restart=True)
