"""The reel document ``NAME.vdubreel/``: one picture, one conformed dub stem, the takes, a shot list.

Layout (docs/reels.md)::

    NAME.vdubreel/
        reel.json        schema_version, the picture, the stem, the takes with their
                         placement, the shots with their frame ranges, timecodes and status
        media/           each shot's frames copied losslessly from the picture (shot_NN.mkv)
        shots/           one shot project per shot, in today's format (shot_NN.vdub/, core/project.py)
        renders/         each dubbed shot rendered by ``reel render`` (shot_NN.mov)
        cache/           disposable: the editor's shot thumbnails

The picture is the master clock: a shot is the frame range ``[start, stop)`` of
the picture. The stem is conformed to the picture (its sample 0 sits
``stem_start_s`` after the picture's first frame, 0 unless both carry a
timecode) and never moves; each take is placed on the stem by its own audio
(``offset_samples``: the stem sample of the take's sample 0, with the match's
confidence). Only the command or the editor that has the reel open writes
``reel.json`` (the batch workers write their shot projects), always atomically;
a change to one shot (:meth:`Reel.commit_shot`) rewrites only that shot.

Everything here is plain data: building a reel (cut detection, matching the
takes, choosing the faces) is :mod:`vdub_studio.pipeline.reel`.
"""

from __future__ import annotations

import contextlib
import enum
import json
import math
import threading
from dataclasses import asdict, dataclass, field, replace
from fractions import Fraction
from pathlib import Path
from typing import Any

import filelock

from vdub_studio.core.atomic import atomic_write_text
from vdub_studio.core.errors import ProjectError
from vdub_studio.core.project import MediaRef, build_document, read_document

#: Current version of ``reel.json``. Bump it and add a step to ``_MIGRATIONS``.
SCHEMA_VERSION = 1
REEL_FILE = "reel.json"
SUFFIX = ".vdubreel"
#: Entries of a reel folder that belong to the reel (never an output, never removed by a failed run of another).
#: ``cache/`` is disposable (the editor's shot thumbnails).
REEL_ENTRIES = (REEL_FILE, "media", "shots", "renders", "cache")
#: One writer of ``reel.json`` at a time in this process (the editor's approvals and its batch's outcomes).
_COMMIT_LOCK = threading.Lock()
#: ... and across processes (the editor and its batch child, two editors on one reel): a lock file in
#: the reel's disposable ``cache/``, held while ``reel.json`` is read, changed and written.
COMMIT_LOCK_FILE = "cache/reel.json.lock"
#: Seconds a writer waits for another process's commit before it gives up with a sentence.
COMMIT_LOCK_TIMEOUT_S = 30.0


class ShotStatus(str, enum.Enum):
    """Where a shot stands in the editor's work."""

    PENDING = "pending"            #: not analysed yet (or its analysis failed: see ``error``)
    ANALYSED = "analysed"          #: analysed, nothing flagged
    NEEDS_REVIEW = "needs review"  #: analysed with warnings, or failed: an editor must look
    APPROVED = "approved"          #: the editor signed it off
    SKIPPED = "skipped"            #: not dubbed (``skip_reason`` says why)


#: A face choice as saved: None (automatic: the largest face), an index from the left,
#: ``[x, y]`` or ``[frame, x, y]`` in pixels of the shot (see ``capture/select.py``).
FaceJSON = int | list[float] | None


def _check_face(v: Any, where: str) -> FaceJSON:
    if v is None or (isinstance(v, int) and not isinstance(v, bool) and v >= 0):
        return v
    if (isinstance(v, list) and len(v) in (2, 3)
            and all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v)):
        return [float(x) if i or len(v) == 2 else int(x) for i, x in enumerate(v)]
    raise ValueError(f"{where}: a face is null, a whole number, [x, y] or [frame, x, y], got {v!r}")


def _num(d: dict, key: str, kind: type | tuple, where: str, *, optional: bool = False) -> Any:
    v = d.get(key)
    if v is None and optional:
        return None
    if key not in d and not optional:
        raise ValueError(f"{where}: missing {key}")
    ok = isinstance(v, kind) and not isinstance(v, bool)
    if ok and isinstance(v, float):
        ok = math.isfinite(v)
    if not ok:
        raise ValueError(f"{where}: {key} must be {'a whole number' if kind is int else 'a number'}, got {v!r}")
    return v


def _text(d: dict, key: str, where: str, *, optional: bool = True) -> str | None:
    v = d.get(key)
    if v is None and optional:
        return None
    if not isinstance(v, str):
        raise ValueError(f"{where}: {key} must be text, got {v!r}")
    return v


@dataclass(frozen=True)
class Take:
    """One recording of the dubber, placed on the stem by its own audio.

    Parameters
    ----------
    name : str
        Unique within the reel (the file's stem, made unique).
    media : MediaRef
        The take's file, relative to the reel folder.
    offset_samples : int or None
        The stem sample at which the take's sample 0 sits (None: not placed).
    rate : int or None
        The stem's sample rate, the unit of ``offset_samples``.
    confidence : float or None
        Normalised correlation of the take with the stem at that place.
    note : str
        Why it was not placed, or which shots it covers none of.
    """

    name: str
    media: MediaRef
    offset_samples: int | None = None
    rate: int | None = None
    confidence: float | None = None
    note: str = ""

    @property
    def placed(self) -> bool:
        """Whether the take was found in the stem."""
        return self.offset_samples is not None

    def start_s(self) -> float | None:
        """Where the take's sample 0 sits on the stem, in seconds (None when not placed)."""
        return None if self.offset_samples is None else self.offset_samples / float(self.rate)

    def to_dict(self) -> dict[str, Any]:
        """The JSON object of the take."""
        return {"name": self.name, "media": asdict(self.media), "offset_samples": self.offset_samples,
                "rate": self.rate, "confidence": self.confidence, "note": self.note}

    @classmethod
    def from_dict(cls, d: Any) -> "Take":
        """Read a saved take (``ValueError`` naming what is wrong)."""
        if not isinstance(d, dict):
            raise ValueError(f"a take must be an object, got {type(d).__name__}")
        name = _text(d, "name", "a take", optional=False)
        where = f"take {name!r}"
        if not isinstance(d.get("media"), dict):
            raise ValueError(f"{where}: media must be an object")
        off = _num(d, "offset_samples", int, where, optional=True)
        rate = _num(d, "rate", int, where, optional=True)
        if off is not None and (rate is None or rate <= 0):
            raise ValueError(f"{where}: a placed take needs a positive rate")
        conf = _num(d, "confidence", (int, float), where, optional=True)
        return cls(name, MediaRef.from_dict(d["media"]), off, rate, None if conf is None else float(conf),
                   _text(d, "note", where) or "")


@dataclass(frozen=True)
class Shot:
    """One shot of the reel: a frame range of the picture and the editor's state of it.

    Parameters
    ----------
    name : str
        Unique within the reel (``shot_01``...); the shot project is ``shots/NAME.vdub``.
    start, stop : int
        Picture frames ``[start, stop)``.
    record_in : str
        Record timecode of ``start`` (the picture's start timecode plus ``start``).
    source_in : str
        Source timecode of ``start`` (the timeline's clip source; the record timecode
        when the shots came from cut detection).
    source_name : str
        The source clip's name in the timeline ("" from cut detection).
    status : ShotStatus
    skip_reason : str
        Why the shot is skipped ("" otherwise).
    notes : str
        The editor's notes.
    take : str or None
        Name of the take that covers the shot (None: none does; the stem alone drives it).
    face : FaceJSON
        Which face of the shot is dubbed (see :data:`FaceJSON`).
    face_auto : bool
        ``face`` was chosen automatically (False once the editor set it).
    face_score : float or None
        Correlation of the chosen face's mouth opening with the original dialogue's loudness.
    faces_seen : int
        Most faces seen at once in the shot.
    error : str
        The last analysis or render error of this shot ("" when none).
    """

    name: str
    start: int
    stop: int
    record_in: str = ""
    source_in: str = ""
    source_name: str = ""
    status: ShotStatus = ShotStatus.PENDING
    skip_reason: str = ""
    notes: str = ""
    take: str | None = None
    face: FaceJSON = None
    face_auto: bool = True
    face_score: float | None = None
    faces_seen: int = 0
    error: str = ""

    @property
    def frames(self) -> int:
        """Length in frames."""
        return self.stop - self.start

    @property
    def project_name(self) -> str:
        """Folder name of the shot project, relative to ``shots/``."""
        return f"{self.name}.vdub"

    def to_dict(self) -> dict[str, Any]:
        """The JSON object of the shot."""
        d = asdict(self)
        d["status"] = self.status.value
        return d

    @classmethod
    def from_dict(cls, d: Any) -> "Shot":
        """Read a saved shot (``ValueError`` naming what is wrong)."""
        if not isinstance(d, dict):
            raise ValueError(f"a shot must be an object, got {type(d).__name__}")
        name = _text(d, "name", "a shot", optional=False)
        if not name or "/" in name or name.startswith("."):
            raise ValueError(f"a shot name must be a plain name, got {name!r}")
        where = f"shot {name!r}"
        start, stop = _num(d, "start", int, where), _num(d, "stop", int, where)
        if not 0 <= start < stop:
            raise ValueError(f"{where}: its frames {start}..{stop} are not a range")
        try:
            status = ShotStatus(d.get("status", "pending"))
        except ValueError:
            raise ValueError(f"{where}: status must be one of {', '.join(s.value for s in ShotStatus)}, "
                             f"got {d.get('status')!r}") from None
        score = _num(d, "face_score", (int, float), where, optional=True)
        face_auto = d.get("face_auto", True)
        if not isinstance(face_auto, bool):
            raise ValueError(f"{where}: face_auto must be true or false")
        return cls(
            name=name, start=start, stop=stop,
            record_in=_text(d, "record_in", where) or "", source_in=_text(d, "source_in", where) or "",
            source_name=_text(d, "source_name", where) or "", status=status,
            skip_reason=_text(d, "skip_reason", where) or "", notes=_text(d, "notes", where) or "",
            take=_text(d, "take", where), face=_check_face(d.get("face"), where), face_auto=face_auto,
            face_score=None if score is None else float(score),
            faces_seen=_num(d, "faces_seen", int, where, optional=True) or 0,
            error=_text(d, "error", where) or "",
        )


@dataclass
class Reel:
    """An open reel. :meth:`load` opens one; mutating methods change memory, :meth:`save` writes.

    Parameters
    ----------
    folder : Path
        The ``NAME.vdubreel`` folder.
    picture : MediaRef
        The reel's picture (every shot is a range of it).
    stem : MediaRef
        The conformed dub stem.
    fps : Fraction
        The picture's frame rate.
    frames : int
        The picture's length in frames.
    start_timecode : str
        The picture's start timecode ("00:00:00:00" when it carries none).
    stem_start_s : float
        Where the stem's sample 0 sits after the picture's first frame.
    timeline : MediaRef or None
        The editorial timeline the shots came from (None: cut detection).
    takes, shots : list
    """

    folder: Path
    picture: MediaRef
    stem: MediaRef
    fps: Fraction
    frames: int
    start_timecode: str = "00:00:00:00"
    stem_start_s: float = 0.0
    timeline: MediaRef | None = None
    takes: list[Take] = field(default_factory=list)
    shots: list[Shot] = field(default_factory=list)

    # ----------------------------------------------------------------- paths
    @property
    def name(self) -> str:
        """Reel name shown to the user."""
        return self.folder.name.removesuffix(SUFFIX)

    def picture_path(self) -> Path:
        """Absolute path of the picture."""
        return self.picture.resolve(self.folder)

    def stem_path(self) -> Path:
        """Absolute path of the stem."""
        return self.stem.resolve(self.folder)

    def take_path(self, take: Take | str) -> Path:
        """Absolute path of a take's file."""
        return self.take(take).media.resolve(self.folder) if isinstance(take, str) else take.media.resolve(self.folder)

    def shot_clip(self, shot: Shot | str) -> Path:
        """The shot's frames, copied from the picture (``media/NAME.mkv``)."""
        return self.folder / "media" / f"{self._name(shot)}.mkv"

    def shot_project(self, shot: Shot | str) -> Path:
        """The shot project folder (``shots/NAME.vdub``)."""
        return self.folder / "shots" / f"{self._name(shot)}.vdub"

    def shot_render(self, shot: Shot | str, suffix: str = ".mov") -> Path:
        """Where ``reel render`` writes the shot (``renders/NAME.mov``)."""
        return self.folder / "renders" / f"{self._name(shot)}{suffix}"

    @staticmethod
    def _name(shot: Shot | str) -> str:
        return shot if isinstance(shot, str) else shot.name

    # -------------------------------------------------------------- lookups
    def shot(self, name: str) -> Shot:
        """The shot called ``name`` (``KeyError`` with the known names otherwise)."""
        for s in self.shots:
            if s.name == name:
                return s
        raise KeyError(f"no shot {name!r} in the reel (it has {', '.join(s.name for s in self.shots)})")

    def take(self, name: str) -> Take:
        """The take called ``name``."""
        for t in self.takes:
            if t.name == name:
                return t
        raise KeyError(f"no take {name!r} in the reel")

    def update_shot(self, name: str, **changes: Any) -> Shot:
        """Replace the fields ``changes`` of shot ``name`` (in memory); return the new shot."""
        for i, s in enumerate(self.shots):
            if s.name == name:
                if "status" in changes:
                    changes["status"] = ShotStatus(changes["status"])
                new = replace(s, **changes)
                self.shots[i] = new
                return new
        raise KeyError(f"no shot {name!r} in the reel")

    def commit_shot(self, name: str, **changes: Any) -> Shot:
        """Change the fields ``changes`` of shot ``name`` and write ``reel.json`` with only that shot changed.

        The file is read again first and only this shot's ``changes`` are applied
        to what it holds, so what another writer saved meanwhile (the editor's
        approval of another shot, a batch's outcome) is kept; afterwards this
        object holds what the file holds. Writers in one process take turns.

        Returns
        -------
        Shot
            The changed shot.

        Raises
        ------
        ProjectError
            The file is damaged or cannot be written (it is then unchanged), or
            it no longer holds the shot.
        KeyError
            This reel holds no shot ``name``.
        """
        self.shot(name)   # KeyError naming the shots, before anything is read or written
        with _COMMIT_LOCK, self._file_lock():
            disk = Reel.load(self.folder) if (self.folder / REEL_FILE).is_file() else self
            try:
                shot = disk.update_shot(name, **changes)
            except KeyError:
                raise ProjectError(f"{self.folder / REEL_FILE} no longer holds the shot {name}; "
                                   "open the reel again") from None
            disk.save()
            self.takes, self.shots = list(disk.takes), list(disk.shots)
            return shot

    @contextlib.contextmanager
    def _file_lock(self):
        """Hold the reel's commit lock file (another process's commit finishes first)."""
        path = self.folder / COMMIT_LOCK_FILE
        try:
            path.parent.mkdir(exist_ok=True)
            lock = filelock.FileLock(path, timeout=COMMIT_LOCK_TIMEOUT_S)
            lock.acquire()
        except filelock.Timeout:
            raise ProjectError(f"{self.folder / REEL_FILE} stays locked by another program for "
                               f"{COMMIT_LOCK_TIMEOUT_S:.0f} s; try again when its work on the reel ends") from None
        except OSError as exc:
            raise ProjectError(f"cannot write {self.folder / REEL_FILE}: {exc.strerror or exc}") from None
        try:
            yield
        finally:
            lock.release()

    def timecode_of(self, frame: int) -> str:
        """Record timecode of picture frame ``frame``."""
        from vdub_studio.core.timecode import frame_to_timecode, timecode_to_frame

        return frame_to_timecode(timecode_to_frame(self.start_timecode, self.fps) + int(frame), self.fps)

    def problems(self) -> list[str]:
        """Sentences naming each inconsistency of the shot list (empty when the reel is sound)."""
        out = []
        names = [s.name for s in self.shots]
        if len(set(names)) != len(names):
            out.append("two shots share a name")
        if len({t.name for t in self.takes}) != len(self.takes):
            out.append("two takes share a name")
        takes = {t.name for t in self.takes}
        last = 0
        for s in sorted(self.shots, key=lambda s: s.start):
            if s.start < last:
                out.append(f"shot {s.name} overlaps the shot before it")
            if s.stop > self.frames:
                out.append(f"shot {s.name} ends at frame {s.stop}, after the picture's {self.frames} frames")
            if s.take is not None and s.take not in takes:
                out.append(f"shot {s.name} names the take {s.take!r}, which the reel does not hold")
            last = max(last, s.stop)
        return out

    def media_problems(self) -> list[str]:
        """Sentences naming each missing or changed media file of the reel."""
        refs = [("picture", self.picture), ("dub stem", self.stem)] + [(f"take {t.name}", t.media)
                                                                        for t in self.takes]
        return [f"{role} {msg}" for role, ref in refs if (msg := ref.problem(self.folder))]

    # ------------------------------------------------------------- document
    def to_dict(self) -> dict[str, Any]:
        """The JSON document of the reel."""
        return {
            "schema_version": SCHEMA_VERSION,
            "picture": asdict(self.picture),
            "stem": asdict(self.stem),
            "timeline": asdict(self.timeline) if self.timeline is not None else None,
            "fps": f"{self.fps.numerator}/{self.fps.denominator}",
            "frames": self.frames,
            "start_timecode": self.start_timecode,
            "stem_start_s": self.stem_start_s,
            "takes": [t.to_dict() for t in self.takes],
            "shots": [s.to_dict() for s in self.shots],
        }

    @classmethod
    def from_dict(cls, folder: Path, data: dict[str, Any]) -> "Reel":
        """Build from a (migrated) document; ``ValueError``/``KeyError``/``TypeError`` name what is wrong."""
        for key in ("picture", "stem"):
            if not isinstance(data.get(key), dict):
                raise ValueError(f"{key} must be an object")
        fps_text = data.get("fps")
        if not isinstance(fps_text, str):
            raise ValueError(f"fps must be text such as '25/1', got {fps_text!r}")
        try:
            fps = Fraction(fps_text)
        except (ValueError, ZeroDivisionError):
            raise ValueError(f"fps must be a rate such as '25/1', got {fps_text!r}") from None
        if fps <= 0:
            raise ValueError(f"fps must be positive, got {fps_text!r}")
        frames = _num(data, "frames", int, "the reel")
        if frames <= 0:
            raise ValueError(f"the picture must have frames, got {frames}")
        stem_start = float(_num(data, "stem_start_s", (int, float), "the reel", optional=True) or 0.0)
        tc = _text(data, "start_timecode", "the reel") or "00:00:00:00"
        from vdub_studio.core.timecode import timecode_to_frame

        timecode_to_frame(tc, fps)  # ValueError for a malformed label
        for key in ("takes", "shots"):
            if not isinstance(data.get(key, []), list):
                raise ValueError(f"{key} must be a list")
        timeline = data.get("timeline")
        if timeline is not None and not isinstance(timeline, dict):
            raise ValueError("timeline must be an object or null")
        reel = cls(
            folder=folder, picture=MediaRef.from_dict(data["picture"]), stem=MediaRef.from_dict(data["stem"]),
            fps=fps, frames=frames, start_timecode=tc, stem_start_s=stem_start,
            timeline=MediaRef.from_dict(timeline) if timeline is not None else None,
            takes=[Take.from_dict(t) for t in data.get("takes", [])],
            shots=[Shot.from_dict(s) for s in data.get("shots", [])],
        )
        problems = reel.problems()
        if problems:
            raise ValueError("; ".join(problems))
        return reel

    @classmethod
    def load(cls, folder: str | Path, *, check_media: bool = False) -> "Reel":
        """Open a reel folder (or its ``reel.json``).

        Raises
        ------
        ProjectError
            One sentence: the folder is not a reel, ``reel.json`` is damaged or
            from a newer VDub Studio, or (with ``check_media``) a media file moved or changed.
        """
        folder = Path(folder)
        if folder.name == REEL_FILE:
            folder = folder.parent
        file = folder / REEL_FILE
        if not file.is_file():
            raise ProjectError(f"{folder} is not a VDub Studio reel (no {REEL_FILE})")
        data = read_document(file, "a reel")
        data = _migrate(data, file)
        reel = build_document(file, lambda d: cls.from_dict(folder, d), data)
        if check_media:
            problems = reel.media_problems()
            if problems:
                raise ProjectError("reel media problem: " + "; ".join(problems))
        return reel

    def save(self) -> None:
        """Write ``reel.json`` atomically.

        Raises
        ------
        ProjectError
            If the folder cannot be written; the file on disk is then unchanged.
        """
        problems = self.problems()
        if problems:
            raise ProjectError(f"the reel {self.name} is inconsistent: {'; '.join(problems)}")
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            atomic_write_text(self.folder / REEL_FILE, json.dumps(self.to_dict(), indent=2))
        except OSError as exc:
            raise ProjectError(f"cannot save the reel in {self.folder}: {exc.strerror or exc}") from None


def _migrate(data: dict[str, Any], file: Path) -> dict[str, Any]:
    version = data.get("schema_version")
    if not isinstance(version, int) or isinstance(version, bool):
        raise ProjectError(f"{file}: no integer schema_version; it is not a VDub Studio reel file")
    if version > SCHEMA_VERSION:
        raise ProjectError(f"{file} has schema version {version}; this VDub Studio reads up to "
                           f"{SCHEMA_VERSION}: update it")
    if version < 1:
        raise ProjectError(f"{file}: schema version {version} is not one VDub Studio wrote")
    while version < SCHEMA_VERSION:
        data = _MIGRATIONS[version](data)
        version = data["schema_version"]
    return data


#: ``_MIGRATIONS[n]`` turns a version-n dictionary into a version-(n+1) one.
_MIGRATIONS: dict[int, Any] = {}
