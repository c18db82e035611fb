"""The project folder ``NAME.vdub/``: what an editor saves and reopens.

Layout::

    NAME.vdub/
        project.json     the document (``core/document.py``): media references, parameters,
                         events, curve edits, gains, face and teeth choices, consent records
        arrays/          captured tracks and other results worth keeping (.npz / .npy)
        cache/           disposable stage results, keyed by content hash
        autosave.json    written by the editor between saves; used for crash recovery

Media paths are stored relative to the project folder, with the file's size and
SHA-256, so that a moved or changed file is detected when the project is
opened. Inputs are never modified. Every write is atomic.

A :class:`Project` is a folder and the document's current value, an immutable
:class:`~vdub_studio.core.document.ProjectSnapshot`. Its fields read that
value; setting one replaces the whole value at once (``project.events = ...``),
so a reader on another thread sees the document before or after an edit,
never half of one, and :meth:`Project.snapshot` costs nothing.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path
from types import MappingProxyType
from typing import Any

from vdub_studio.core.atomic import atomic_write_text
from vdub_studio.core.document import (FACE_ROLES, SCHEMA_VERSION, FaceChoice, LegacyResults, MediaRef,
                                       ProjectSnapshot, ShotPlacement, build_document, face_choice, file_sha256,
                                       legacy_results, migrate, read_document)
from vdub_studio.core.errors import ProjectError
from vdub_studio.core.params import PARAM_EFFECTS, MethodParams, change_effect, param_effect

#: Names other modules import from here (the document's types live in ``core/document.py``, ``core/params.py``).
__all__ = ["AUTOSAVE_FILE", "FACE_ROLES", "PARAM_EFFECTS", "PROJECT_FILE", "SCHEMA_VERSION", "SUFFIX", "FaceChoice",
           "MediaRef", "MethodParams", "Project", "ProjectSnapshot", "ShotPlacement", "change_effect", "face_choice",
           "build_document", "file_sha256", "param_effect", "read_document"]

PROJECT_FILE = "project.json"
AUTOSAVE_FILE = "autosave.json"
SUFFIX = ".vdub"


def _field(name: str) -> property:
    """A document field of :class:`Project`: reads the current snapshot, a set replaces it."""
    def get(self: "Project") -> Any:
        return getattr(self._doc, name)

    def put(self: "Project", value: Any) -> None:
        self._doc = self._doc.with_(**{name: value})

    return property(get, put, doc=f"The document's ``{name}`` (see :class:`ProjectSnapshot`).")


class Project:
    """An open project: its folder and its document.

    Use :meth:`create` for a new one and :meth:`load` to open one. Setting a
    field only changes memory; :meth:`save` writes ``project.json``.

    Parameters
    ----------
    folder : path
    target, dubber, dub_audio : MediaRef or None
    script, target_script : str or None
    params : MethodParams, optional
    events, curve_overrides, consent : sequence, optional
    **choices
        Any other field of :class:`ProjectSnapshot` (``gains``, ``target_face``, ``teeth_frame``, ...).

    Examples
    --------
    >>> ref = MediaRef("a.mp4", 0, "")
    >>> p = Project(Path("x.vdub"), ref, ref, gains={"jawOpen": 1.5}, target_face=[10, 20])
    >>> s = p.snapshot()
    >>> p.teeth_frame = 7
    >>> s.gain_map(), s.target_face, s.teeth_frame, p.teeth_frame
    ({'jawOpen': 1.5}, (10, 20), None, 7)
    """

    target = _field("target")
    dubber = _field("dubber")            #: None: an audio-driven project (the stem alone drives the mouth)
    dub_audio = _field("dub_audio")
    script = _field("script")
    target_script = _field("target_script")  #: what the actor says in the shot (aligns the actor's own phones)
    params = _field("params")
    events = _field("events")
    curve_overrides = _field("curve_overrides")
    gains = _field("gains")
    target_face = _field("target_face")
    dubber_face = _field("dubber_face")
    teeth_frame = _field("teeth_frame")
    suppressed = _field("suppressed")
    shot = _field("shot")
    reel_shot = _field("reel_shot")
    consent = _field("consent")

    def __init__(self, folder: str | Path, target: MediaRef, dubber: MediaRef | None, dub_audio: MediaRef | None = None,
                 script: str | None = None, params: MethodParams | None = None, events=(), curve_overrides=(),
                 consent=(), target_script: str | None = None, **choices: Any) -> None:
        self.folder = Path(folder)
        self._doc = ProjectSnapshot(target, dubber, dub_audio, script, target_script, params or MethodParams()).with_(
            events=events, curve_overrides=curve_overrides, consent=consent, **choices)
        #: Computed values an older file kept in the document (read until the cache has them; never saved).
        self.legacy: LegacyResults = LegacyResults()

    @classmethod
    def of(cls, folder: str | Path, document: ProjectSnapshot) -> "Project":
        """The project in ``folder`` holding ``document`` (a worker's own copy of a snapshot, for instance)."""
        proj = cls.__new__(cls)
        proj.folder, proj._doc, proj.legacy = Path(folder), document, LegacyResults()
        return proj

    def snapshot(self) -> ProjectSnapshot:
        """The document as it is now: immutable and picklable, exactly what :meth:`save` writes."""
        return self._doc

    def update(self, **changes: Any) -> None:
        """Change several fields of the document in one step (one new snapshot)."""
        self._doc = self._doc.with_(**changes)

    def face(self, role: str) -> FaceChoice:
        """The face followed in the "target" or "dubber" clip (None: the capture's default)."""
        return self._doc.face(role)

    def set_face(self, role: str, choice: Any) -> None:
        """Choose the face followed in ``role``'s clip."""
        self._doc.face(role)   # checks the role
        self.update(**{f"{role}_face": choice})

    def gain_map(self) -> dict[str, float]:
        """The per-curve gains as a (new) dict."""
        return self._doc.gain_map()

    @property
    def extra(self) -> MappingProxyType:
        """What the file held that this version does not know (read-only; written back as it was read)."""
        return MappingProxyType(self._doc.extra_map())

    def __repr__(self) -> str:
        return f"Project({str(self.folder)!r})"

    # ----------------------------------------------------------------- paths
    @property
    def arrays_dir(self) -> Path:
        """Folder of the results worth keeping."""
        return self.folder / "arrays"

    @property
    def cache_dir(self) -> Path:
        """Folder of disposable stage results."""
        return self.folder / "cache"

    @property
    def name(self) -> str:
        """Project name shown to the user."""
        return self.folder.name.removesuffix(SUFFIX)

    def target_path(self) -> Path:
        """Absolute path of the target (actor) clip."""
        return self.target.resolve(self.folder)

    def dubber_path(self) -> Path | None:
        """Absolute path of the dubber clip (None in an audio-driven project)."""
        return None if self.dubber is None else self.dubber.resolve(self.folder)

    def dub_audio_path(self) -> Path:
        """The dubbed audio: its own file if given, otherwise the dubber clip's audio."""
        return (self.dub_audio or self.dubber).resolve(self.folder)

    # ------------------------------------------------------------- lifecycle
    @classmethod
    def create(
        cls,
        folder: str | Path,
        target: str | Path,
        dubber: str | Path | None,
        *,
        dub_audio: str | Path | None = None,
        script: str | None = None,
        params: MethodParams | None = None,
        target_script: str | None = None,
    ) -> "Project":
        """Create a new project folder and save it.

        Without a ``dubber`` clip the project is audio-driven and needs ``dub_audio``.

        Raises
        ------
        ProjectError
            If a media file is missing or ``folder`` holds another project.
        """
        folder = Path(folder)
        if dubber is None and not dub_audio:
            raise ProjectError("a project needs a dubber clip or a dub audio file (or both)")
        if (folder / PROJECT_FILE).exists():
            raise ProjectError(f"{folder} already holds a project; open it instead")
        if folder.exists() and not folder.is_dir():
            raise ProjectError(f"cannot create the project {folder}: it is a file, not a folder")
        if folder.is_dir() and any(folder.iterdir()):
            raise ProjectError(f"cannot create a project in {folder}: the folder holds other files; "
                               "choose a new or empty folder")
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ProjectError(f"cannot create the project folder {folder}: {exc.strerror}") from None
        proj = cls(
            folder=folder,
            target=MediaRef.of(target, folder),
            dubber=MediaRef.of(dubber, folder) if dubber is not None else None,
            dub_audio=MediaRef.of(dub_audio, folder) if dub_audio else None,
            script=script,
            params=params or MethodParams(),
            target_script=target_script,
        )
        proj.save()
        return proj

    @classmethod
    def load(cls, folder: str | Path, *, check_media: bool = True, recover: bool = False) -> "Project":
        """Open a project folder.

        Parameters
        ----------
        folder : path
            The ``NAME.vdub`` folder (or its ``project.json``).
        check_media : bool
            Verify that every referenced media file exists and is unchanged.
        recover : bool
            Read ``autosave.json`` instead of ``project.json`` (after a crash).

        Raises
        ------
        ProjectError
            If the folder is not a project, the file is damaged, or (with
            ``check_media``) media files moved or changed; the message names them.
        """
        folder = Path(folder)
        if folder.name == PROJECT_FILE:
            folder = folder.parent
        file = folder / (AUTOSAVE_FILE if recover else PROJECT_FILE)
        if not file.is_file():
            raise ProjectError(f"{folder} is not a VDub Studio project (no {file.name})")
        data = read_document(file, "a project")
        try:
            data = migrate(data)
        except ProjectError as exc:
            raise ProjectError(f"{file}: {exc}") from None
        proj = build_document(file, lambda d: cls._from_dict(folder, d), data)
        if check_media:
            problems = proj.media_problems()
            if problems:
                raise ProjectError("project media problem: " + "; ".join(problems))
        return proj

    def media_problems(self) -> list[str]:
        """Sentences naming each missing or changed media file (empty when all are intact)."""
        refs = [("target", self.target)] + ([("dubber", self.dubber)] if self.dubber is not None else [])
        if self.dub_audio is not None:
            refs.append(("dub audio", self.dub_audio))
        return [f"{role} {msg}" for role, ref in refs if (msg := ref.problem(self.folder))]

    def relink(self, role: str, new_path: str | Path) -> None:
        """Point ``role`` ("target", "dubber" or "dub_audio") at a moved file."""
        if role not in ("target", "dubber", "dub_audio"):
            raise ValueError(f"unknown media role {role!r}")
        setattr(self, role, MediaRef.of(new_path, self.folder))

    def to_dict(self) -> dict[str, Any]:
        """The JSON document of the project (the snapshot's :meth:`~ProjectSnapshot.to_dict`)."""
        return self._doc.to_dict()

    @classmethod
    def _from_dict(cls, folder: Path, data: dict[str, Any]) -> "Project":
        proj = cls.of(folder, ProjectSnapshot.from_dict(data))
        proj.legacy = legacy_results(data)
        return proj

    def save(self) -> None:
        """Write ``project.json`` atomically and drop any autosave.

        Raises
        ------
        ProjectError
            If the folder cannot be written (read-only, disk full); the file on disk is then unchanged.
        """
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            self.arrays_dir.mkdir(exist_ok=True)
            atomic_write_text(self.folder / PROJECT_FILE, json.dumps(self.to_dict(), indent=2))
            (self.folder / AUTOSAVE_FILE).unlink(missing_ok=True)
        except OSError as exc:
            raise ProjectError(f"cannot save the project in {self.folder}: {exc.strerror or exc}") from None

    def autosave(self) -> None:
        """Write ``autosave.json`` atomically (``project.json`` is untouched)."""
        try:
            atomic_write_text(self.folder / AUTOSAVE_FILE, json.dumps(self.to_dict(), indent=2))
        except OSError as exc:
            raise ProjectError(f"cannot autosave the project in {self.folder}: {exc.strerror or exc}") from None

    def has_recovery(self) -> bool:
        """Whether an autosave newer than the last save exists (the editor crashed)."""
        auto, main = self.folder / AUTOSAVE_FILE, self.folder / PROJECT_FILE
        return auto.is_file() and (not main.is_file() or auto.stat().st_mtime >= main.stat().st_mtime)

    def save_as(self, folder: str | Path) -> "Project":
        """Save a copy under ``folder`` (media references are re-based) and return it."""
        folder = Path(folder)
        if (folder / PROJECT_FILE).exists():
            raise ProjectError(f"{folder} already holds a project")
        folder.mkdir(parents=True, exist_ok=True)

        def rebase(ref: MediaRef | None) -> MediaRef | None:
            if ref is None:
                return None
            p = ref.resolve(self.folder)
            try:
                rel = Path(os.path.relpath(p, folder.resolve())).as_posix()
            except ValueError:
                rel = p.as_posix()
            return MediaRef(rel, ref.size, ref.sha256)

        doc = self._doc
        new = Project.of(folder, doc.with_(target=rebase(doc.target), dubber=rebase(doc.dubber),
                                           dub_audio=rebase(doc.dub_audio)))
        new.legacy = self.legacy
        # the tracks and the stage cache come along, so the copy needs no re-analysis
        for src, dst in ((self.arrays_dir, new.arrays_dir), (self.cache_dir, new.cache_dir)):
            if src.is_dir():
                dst.mkdir(parents=True, exist_ok=True)
                for f in src.iterdir():
                    if f.is_file():
                        shutil.copy2(f, dst / f.name)
        new.save()
        return new
