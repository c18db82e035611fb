"""The project document: every choice the editor saves, as one immutable value.

:class:`ProjectSnapshot` is both what ``project.json`` holds (its
:meth:`~ProjectSnapshot.to_dict` is the file) and what a worker computes from:
frozen, made of tuples and frozen dataclasses, so it can be handed to another
thread or pickled to another process, and a later edit cannot change it. The
open :class:`~vdub_studio.core.project.Project` holds the current snapshot and
replaces it on each edit.

Computed results (the analysis summary, the estimated offset, the speaking
face's scores, a batch's analysis mark) are not part of it: they are kept in
the project's cache (``pipeline/graph.py``, ``pipeline/stages.py``).

File layout (``schema_version`` 3)::

    {"schema_version": 3,
     "media": {"target": {path, size, sha256}, "dubber": ..., "dub_audio": ...},
     "script": ..., "target_script": ..., "params": {...}, "events": [...],
     "curve_overrides": [{"name", "keys": [[frame, value], ...], "interpolation"}],
     "gains": {curve: gain}, "faces": {"target": choice, "dubber": choice},
     "teeth_frame": frame | null, "suppressed_events": [[start, end], ...],
     "shot": {clip, frames, stem_start_s, dubber_start_s, placement_confidence} | null,
     "reel_shot": name | null, "consent": [...], "extra": {...}}

``extra`` holds only what this version does not know (keys a newer VDub Studio
wrote), kept as it was read and written back untouched.
"""

from __future__ import annotations

import hashlib
import json
import math
import numbers
import os
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from collections.abc import Callable
from typing import Any, TypeVar, Union

from vdub_studio.core.consent import ConsentRecord
from vdub_studio.core.curves import CurveOverride
from vdub_studio.core.errors import ProjectError
from vdub_studio.core.events import LipEvent
from vdub_studio.core.params import MethodParams

#: Current version of ``project.json``. Bump it and add a step to ``_MIGRATIONS``.
SCHEMA_VERSION = 3

#: A face chosen in a clip: an index from the left, an ``(x, y)`` pixel, a ``(frame, x, y)`` pick,
#: or None (the capture's default).
FaceChoice = Union[int, tuple[float, ...], None]

#: The clips whose face the editor chooses.
FACE_ROLES = ("target", "dubber")

#: What older files kept in ``extra`` that is computed, not chosen: read (see :class:`LegacyResults`), never saved.
LEGACY_RESULT_KEYS = ("analysis", "target_speaker", "dubber_speaker", "reel_analysis", "metrics")


def file_sha256(path: str | Path, *, chunk: int = 1 << 20) -> str:
    """SHA-256 of a file, read in chunks."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        while block := fh.read(chunk):
            h.update(block)
    return h.hexdigest()


@dataclass(frozen=True)
class MediaRef:
    """A reference to an input file, relative to the project folder.

    Parameters
    ----------
    path : str
        Path relative to the project folder (POSIX separators), or absolute
        when no relative path exists (another drive).
    size : int
        File size in bytes when referenced.
    sha256 : str
        Content hash when referenced.
    """

    path: str
    size: int
    sha256: str

    @classmethod
    def of(cls, file: str | Path, project_dir: str | Path) -> "MediaRef":
        """Reference ``file`` from ``project_dir`` (hashing it)."""
        file = Path(file).resolve()
        if not file.is_file():
            raise ProjectError(f"media file not found: {file}")
        try:
            rel = Path(os.path.relpath(file, Path(project_dir).resolve())).as_posix()
        except ValueError:
            rel = file.as_posix()
        return cls(rel, file.stat().st_size, file_sha256(file))

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "MediaRef":
        """Read a saved reference, checking the types (``ValueError`` otherwise)."""
        ref = cls(**d)
        if not isinstance(ref.path, str) or not ref.path:
            raise ValueError(f"a media path must be text, got {ref.path!r}")
        if not isinstance(ref.size, int) or isinstance(ref.size, bool) or ref.size < 0:
            raise ValueError(f"a media size must be a whole number, got {ref.size!r}")
        if not isinstance(ref.sha256, str):
            raise ValueError(f"a media hash must be text, got {ref.sha256!r}")
        return ref

    def resolve(self, project_dir: str | Path) -> Path:
        """Absolute path of the referenced file."""
        p = Path(self.path)
        return p if p.is_absolute() else (Path(project_dir) / p).resolve()

    def problem(self, project_dir: str | Path) -> str | None:
        """A sentence describing what is wrong with the file now, or None if it is intact."""
        p = self.resolve(project_dir)
        if p.exists() and not p.is_file():
            return f"{p} is not a regular file (a folder or a device); relink the project to the clip"
        if not p.is_file():
            return f"{p} is missing (was it moved or renamed?)"
        if p.stat().st_size != self.size or file_sha256(p) != self.sha256:
            return f"{p} has changed since it was added to the project"
        return None


def _number(v: Any) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool) and math.isfinite(v)


def face_choice(value: Any) -> FaceChoice:
    """A face choice as the document keeps it (``ValueError`` for anything else).

    Whole numbers stay whole, so that the capture's cache key of a saved
    choice does not change.

    Examples
    --------
    >>> face_choice([10, 20.5]), face_choice(1), face_choice(None)
    ((10, 20.5), 1, None)
    """
    if value is None:
        return None
    if isinstance(value, numbers.Integral) and not isinstance(value, bool) and value >= 0:
        return int(value)
    if isinstance(value, (list, tuple)) and len(value) in (2, 3) and all(_number(v) for v in value):
        return tuple(int(v) if isinstance(v, numbers.Integral) else float(v) for v in value)
    raise ValueError(f"a face choice must be an index, an [x, y] pixel or a [frame, x, y] pick, got {value!r}")


def _json_face(choice: FaceChoice) -> Any:
    return list(choice) if isinstance(choice, tuple) else choice


@dataclass(frozen=True)
class ShotPlacement:
    """Where a shot project sits in the longer clip it was cut from (``--cuts split``, a reel).

    Attributes
    ----------
    clip : str
        The whole clip.
    frames : (int, int)
        The shot's frames ``[start, stop)`` in that clip.
    stem_start_s : float or None
        Where the dub stem's sample 0 sits on the shot's own timeline.
    dubber_start_s : float or None
        Where the dubber's take starts on the shot's timeline (found once in the whole stem).
    placement_confidence : float or None
        The take's match confidence in the whole stem.
    """

    clip: str
    frames: tuple[int, int]
    stem_start_s: float | None = None
    dubber_start_s: float | None = None
    placement_confidence: float | None = None

    def to_dict(self) -> dict[str, Any]:
        """The saved record (absent values left out)."""
        out: dict[str, Any] = {"clip": self.clip, "frames": list(self.frames)}
        for k in ("stem_start_s", "dubber_start_s", "placement_confidence"):
            if getattr(self, k) is not None:
                out[k] = getattr(self, k)
        return out

    @classmethod
    def from_dict(cls, d: Any) -> "ShotPlacement":
        """Read a saved record (``ValueError`` for a bad one)."""
        if not isinstance(d, dict) or not isinstance(d.get("clip"), str):
            raise ValueError(f"a shot placement must name its clip, got {str(d)[:60]}")
        frames = d.get("frames")
        if not (isinstance(frames, (list, tuple)) and len(frames) == 2
                and all(isinstance(f, numbers.Integral) and not isinstance(f, bool) for f in frames)):
            raise ValueError(f"a shot placement's frames must be [start, stop], got {frames!r}")
        opt = {}
        for k in ("stem_start_s", "dubber_start_s", "placement_confidence"):
            v = d.get(k)
            if v is not None and not _number(v):
                raise ValueError(f"the shot placement's {k} must be a number, got {v!r}")
            opt[k] = v if v is None or isinstance(v, int) else float(v)   # as saved: the batch hashes it
        return cls(d["clip"], (int(frames[0]), int(frames[1])), **opt)


@dataclass(frozen=True)
class LegacyResults:
    """Computed values an older project file kept in its ``extra`` (read-only, never saved again).

    Readers fall back to them until the cache has its own copy (the next analysis).
    """

    values: tuple[tuple[str, str], ...] = ()

    def get(self, key: str) -> Any:
        """The value saved under ``key`` (None when absent)."""
        for k, text in self.values:
            if k == key:
                return json.loads(text)
        return None


@dataclass(frozen=True)
class ProjectSnapshot:
    """The project document at one moment: what is saved, and what a worker computes from.

    Attributes
    ----------
    target, dubber, dub_audio : MediaRef or None
        The clips (``dubber`` None: audio-driven; ``dub_audio`` None: the dubber clip's audio is the dub).
    script, target_script : str or None
        What the dub says, and what the actor says in the shot.
    params : MethodParams
    events : tuple of LipEvent
        Sorted by start.
    curve_overrides : tuple of CurveOverride
        Key-framed overrides, sorted by curve name.
    gains : tuple of (str, float)
        Per-curve gains, sorted by curve name (:meth:`gain_map` as a dict).
    target_face, dubber_face : FaceChoice
        The face followed in each clip.
    teeth_frame : int or None
        The teeth proxies' source frame (None: automatic).
    suppressed : tuple of (float, float)
        Spans (seconds) where the editor deleted a detected event (re-detection skips them).
    shot : ShotPlacement or None
        Where the shot sits in a longer clip.
    reel_shot : str or None
        The reel shot this project is (``pipeline/reel.py``).
    consent : tuple of ConsentRecord
    extra : tuple of (str, str)
        Keys this version does not know, with their JSON text, written back untouched.
    """

    target: MediaRef
    dubber: MediaRef | None
    dub_audio: MediaRef | None = None
    script: str | None = None
    target_script: str | None = None
    params: MethodParams = field(default_factory=MethodParams)
    events: tuple[LipEvent, ...] = ()
    curve_overrides: tuple[CurveOverride, ...] = ()
    gains: tuple[tuple[str, float], ...] = ()
    target_face: FaceChoice = None
    dubber_face: FaceChoice = None
    teeth_frame: int | None = None
    suppressed: tuple[tuple[float, float], ...] = ()
    shot: ShotPlacement | None = None
    reel_shot: str | None = None
    consent: tuple[ConsentRecord, ...] = ()
    extra: tuple[tuple[str, str], ...] = ()

    def gain_map(self) -> dict[str, float]:
        """The gains as a ``{curve: gain}`` dict (a new one each call)."""
        return dict(self.gains)

    def face(self, role: str) -> FaceChoice:
        """The face followed in the "target" or "dubber" clip."""
        if role not in FACE_ROLES:
            raise ValueError(f"role must be 'target' or 'dubber', got {role!r}")
        return self.target_face if role == "target" else self.dubber_face

    def extra_map(self) -> dict[str, Any]:
        """The unknown keys as a (new) dictionary."""
        return {k: json.loads(v) for k, v in self.extra}

    def with_(self, **changes: Any) -> "ProjectSnapshot":
        """A copy with ``changes``, each normalised to the document's types (lists become tuples, etc.).

        Examples
        --------
        >>> ref = MediaRef("a.mp4", 0, "")
        >>> s = ProjectSnapshot(ref, ref).with_(gains={"jawOpen": 1.5}, target_face=[10, 20])
        >>> s.gain_map(), s.target_face
        ({'jawOpen': 1.5}, (10, 20))
        """
        return replace(self, **{k: _normalise(k, v) for k, v in changes.items()})

    # ------------------------------------------------------------- the file
    def to_dict(self) -> dict[str, Any]:
        """The JSON document of the project (``project.json``)."""
        return {
            "schema_version": SCHEMA_VERSION,
            "media": {
                "target": asdict(self.target),
                "dubber": asdict(self.dubber) if self.dubber else None,
                "dub_audio": asdict(self.dub_audio) if self.dub_audio else None,
            },
            "script": self.script,
            **({"target_script": self.target_script} if self.target_script is not None else {}),
            "params": asdict(self.params),
            "events": [e.to_dict() for e in self.events],
            "curve_overrides": [o.to_dict() for o in self.curve_overrides],
            "gains": self.gain_map(),
            "faces": {"target": _json_face(self.target_face), "dubber": _json_face(self.dubber_face)},
            "teeth_frame": self.teeth_frame,
            "suppressed_events": [[a, b] for a, b in self.suppressed],
            "shot": None if self.shot is None else self.shot.to_dict(),
            "reel_shot": self.reel_shot,
            "consent": [r.to_dict() for r in self.consent],
            "extra": self.extra_map(),
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "ProjectSnapshot":
        """Read a current-version document (``ValueError``/``KeyError``/``TypeError`` for a damaged one)."""
        media = _typed(data, "media", dict)
        for key in ("script", "target_script", "reel_shot"):
            if data.get(key) is not None and not isinstance(data[key], str):
                raise ValueError(f"{key} must be text")
        if not media.get("dubber") and not media.get("dub_audio"):
            raise ValueError("the project has neither a dubber clip nor a dub audio file")
        faces = _typed(data, "faces", dict, {})
        return cls(
            target=MediaRef.from_dict(_typed(media, "target", dict)),
            dubber=MediaRef.from_dict(_typed(media, "dubber", dict)) if media.get("dubber") else None,
            dub_audio=MediaRef.from_dict(_typed(media, "dub_audio", dict)) if media.get("dub_audio") else None,
            script=data.get("script"), target_script=data.get("target_script"),
            params=MethodParams.from_dict(_typed(data, "params", dict, {})),
        ).with_(
            events=[LipEvent.from_dict(_typed({"event": e}, "event", dict)) for e in _typed(data, "events", list, [])],
            curve_overrides=[_checked_override(d) for d in _typed(data, "curve_overrides", list, [])
                             if not (isinstance(d, dict) and d.get("keys") == [])],
            gains=_typed(data, "gains", dict, {}),
            target_face=faces.get("target"), dubber_face=faces.get("dubber"),
            teeth_frame=data.get("teeth_frame"),
            suppressed=_typed(data, "suppressed_events", list, []),
            shot=data.get("shot"), reel_shot=data.get("reel_shot"),
            consent=[ConsentRecord.from_dict(r) for r in _typed(data, "consent", list, [])],
            extra=_typed(data, "extra", dict, {}),
        )


def _checked_gains(d: Any) -> tuple[tuple[str, float], ...]:
    if not isinstance(d, dict):
        raise ValueError(f"gains must be an object, got {type(d).__name__}")
    for k, v in d.items():
        if not (_number(v) and v >= 0):
            raise ValueError(f"the gain of {k} must be a finite number >= 0, got {v!r}")
    return tuple(sorted((str(k), float(v)) for k, v in d.items()))


def _checked_spans(spans: Any) -> tuple[tuple[float, float], ...]:
    out = []
    for s in spans:
        if not (isinstance(s, (list, tuple)) and len(s) == 2 and _number(s[0]) and _number(s[1])):
            raise ValueError(f"a suppressed span must be [start, end] in seconds, got {s!r}")
        out.append((float(s[0]), float(s[1])))
    return tuple(out)


def _checked_teeth(v: Any) -> int | None:
    if v is None:
        return None
    if not (isinstance(v, int) and not isinstance(v, bool) and v >= 0):
        raise ValueError(f"teeth_frame must be a frame number, got {v!r}")
    return v


def _normalise(name: str, v: Any) -> Any:
    """``v`` as the document keeps field ``name``."""
    if name in ("events", "consent"):
        return tuple(v)
    if name == "curve_overrides":
        return tuple(sorted((o if isinstance(o, CurveOverride) else CurveOverride.from_dict(o) for o in v),
                            key=lambda o: o.name))
    if name == "gains":
        return _checked_gains(dict(v))
    if name in ("target_face", "dubber_face"):
        return face_choice(v)
    if name == "teeth_frame":
        return _checked_teeth(v)
    if name == "suppressed":
        return _checked_spans(v)
    if name == "shot":
        return v if v is None or isinstance(v, ShotPlacement) else ShotPlacement.from_dict(v)
    if name == "extra":
        if not isinstance(v, tuple):
            v = tuple((str(k), json.dumps(x)) for k, x in dict(v).items())
        return v
    return v


def _typed(d: dict[str, Any], key: str, kind: type, default: Any = ...) -> Any:
    """``d[key]``, checked to be a ``kind`` (``ValueError`` naming the key otherwise)."""
    if key not in d or (default is not ... and d[key] is None):
        if default is ...:
            raise KeyError(key)
        return default
    v = d[key]
    if not isinstance(v, kind):
        raise ValueError(f"{key} must be {'an object' if kind is dict else 'a list'}, got {type(v).__name__}")
    return v


def _checked_override(d: Any) -> CurveOverride:
    """A saved curve override, checked to be ``{"name": str, "keys": [[frame, value], ...]}``."""
    if not isinstance(d, dict) or not isinstance(d.get("name"), str) or not isinstance(d.get("keys"), list):
        raise ValueError(f"a curve override must have a name and keys, got {str(d)[:60]}")
    for k in d["keys"]:
        if not (isinstance(k, list) and len(k) == 2 and _number(k[0]) and float(k[0]).is_integer() and k[0] >= 0
                and _number(k[1])):
            raise ValueError(f"the keys of the curve override {d['name']!r} must be [frame, value] pairs, got {k!r}")
    if not isinstance(d.get("interpolation", "linear"), str):
        raise ValueError(f"the interpolation of the curve override {d['name']!r} must be text")
    return CurveOverride.from_dict(d)


# ------------------------------------------------------------------ reading
T = TypeVar("T")


def read_document(file: Path, kind: str) -> dict[str, Any]:
    """The JSON object saved in ``file`` (a project or a reel); one sentence if it cannot be.

    Parameters
    ----------
    file : Path
        The document.
    kind : str
        What it should hold, for the message ("a project", "a reel").

    Raises
    ------
    ProjectError
        The file cannot be read, is not JSON, nests too deeply, or holds something else than an object.
    """
    try:
        data = json.loads(Path(file).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        what = "nested too deeply" if isinstance(exc, RecursionError) else str(exc)
        raise ProjectError(f"{file} is damaged and cannot be read ({what}); restore it from a backup") from None
    if not isinstance(data, dict):
        raise ProjectError(f"{file} is damaged: it holds a {type(data).__name__}, not {kind}")
    return data


def build_document(file: Path, build: Callable[[dict[str, Any]], T], data: dict[str, Any]) -> T:
    """``build(data)``, a malformed field of the document read from ``file`` becoming one sentence.

    Raises
    ------
    ProjectError
        Naming ``file`` and the field, when ``build`` finds one missing or of the wrong kind.
    """
    try:
        return build(data)
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        what = f"missing {exc}" if isinstance(exc, KeyError) else str(exc)
        raise ProjectError(f"{file} is damaged ({what}); restore it from a backup") from None


def migrate(data: dict[str, Any]) -> dict[str, Any]:
    """A saved project document brought to :data:`SCHEMA_VERSION` in integer steps.

    Raises
    ------
    ProjectError
        Without an integer ``schema_version``, or for one newer than this version reads.
    """
    version = data.get("schema_version")
    if not isinstance(version, int) or isinstance(version, bool):
        raise ProjectError("no integer schema_version; it is not a VDub Studio project file")
    if version > SCHEMA_VERSION:
        raise ProjectError(
            f"project.json has schema version {version}; this VDub Studio reads up to {SCHEMA_VERSION}: update it"
        )
    if version < 1:
        raise ProjectError(f"project.json has schema version {version}; versions start at 1")
    while version < SCHEMA_VERSION:
        data = _MIGRATIONS[version](data)
        version = data["schema_version"]
    return data


def _v1_to_v2(data: dict[str, Any]) -> dict[str, Any]:
    """Version 2 adds the consent records (none in a version-1 project).

    The bump keeps an older VDub Studio from opening, and on save silently
    dropping, a project's consent records.
    """
    return {**data, "consent": [], "schema_version": 2}


def _v2_to_v3(data: dict[str, Any]) -> dict[str, Any]:
    """Version 3 gives the editor's choices kept in ``extra`` their own typed keys.

    The gains, the face and teeth choices, the suppressed spans and a shot's
    placement leave ``extra``; the computed values it held (the analysis
    summary, the speaking-face scores, a batch's mark) go to
    ``legacy_results``, read until the cache has its own copy and not saved
    again. What is left in ``extra`` is kept as it was.
    """
    extra = data.get("extra")
    extra = dict(extra) if isinstance(extra, dict) else {}
    out = {k: v for k, v in data.items() if k != "extra"}
    teeth = extra.pop("teeth_frame", None)
    if isinstance(teeth, str) and teeth.strip().isdigit():   # early editors saved it as text
        teeth = int(teeth)
    out.update(gains=extra.pop("gains", {}), suppressed_events=extra.pop("suppressed_events", []),
               faces={"target": extra.pop("target_face", None), "dubber": extra.pop("dubber_face", None)},
               teeth_frame=teeth, shot=extra.pop("shot", None), reel_shot=extra.pop("reel_shot", None))
    out["legacy_results"] = {k: extra.pop(k) for k in LEGACY_RESULT_KEYS if k in extra}
    out.update(extra=extra, schema_version=3)
    return out


#: ``_MIGRATIONS[n]`` turns a version-n dictionary into a version-(n+1) one.
_MIGRATIONS: dict[int, Any] = {1: _v1_to_v2, 2: _v2_to_v3}


def legacy_results(data: dict[str, Any]) -> LegacyResults:
    """The computed values a migrated document brought along (see :func:`_v2_to_v3`)."""
    found = data.get("legacy_results")
    if not isinstance(found, dict):
        return LegacyResults()
    return LegacyResults(tuple((str(k), json.dumps(v, default=str)) for k, v in sorted(found.items())))
