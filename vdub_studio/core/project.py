"""The project folder ``NAME.vdub/``: what an editor saves and reopens.

Layout::

    NAME.vdub/
        project.json     schema_version, media references, parameters, events, curve edits,
                         consent records (``core/consent.py``)
        arrays/          captured tracks and other results worth keeping (.npz / .npy)
        cache/           disposable stage results, keyed by content hash
        autosave.json    written by the editor between saves; used for crash recovery

Media paths are stored relative to the project folder, with the file's size and
SHA-256, so that a moved or changed file is detected when the project is
opened. Inputs are never modified. Every write is atomic.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import shutil
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from vdub_studio.core.atomic import atomic_write_text
from vdub_studio.core.consent import ConsentRecord
from vdub_studio.core.errors import ProjectError
from vdub_studio.core.events import LipEvent

#: Current version of ``project.json``. Bump it and add a step to ``_MIGRATIONS``.
SCHEMA_VERSION = 2
PROJECT_FILE = "project.json"
AUTOSAVE_FILE = "autosave.json"
SUFFIX = ".vdub"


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


#: What a parameter's change does to the result (the ``effect`` metadata of each :class:`MethodParams` field),
#: from the least to the most work: ``render`` (read per frame: only the frames are drawn again),
#: ``motion`` (the motion is brought up to date where the edit reaches), ``whole_motion`` (the
#: retrieval and enforcement of every frame are solved again), ``new_motion`` (another motion
#: altogether: the dubber or the source moved; it is rebuilt from the cached stages).
PARAM_EFFECTS = ("render", "motion", "whole_motion", "new_motion")


def _param(default: Any, effect: str = "motion") -> Any:
    """A :class:`MethodParams` field with its ``effect`` (one of :data:`PARAM_EFFECTS`)."""
    return field(default=default, metadata={"effect": effect})


@dataclass(frozen=True)
class MethodParams:
    """Parameters of the method that the editor can change in the inspector.

    Every field has a default; unknown fields in a saved file are ignored and
    missing ones take their defaults, so parameters can be added without a
    schema bump. Each field says in its metadata what its change does
    (:data:`PARAM_EFFECTS`, :func:`param_effect`).
    """

    w_b: float = _param(1.0, "whole_motion")       #: weight of the retrieval data term (paper Eq. 5)
    w_m: float = _param(10.0, "whole_motion")      #: weight of the retrieval motion term (paper Eq. 6)
    w_f: float = _param(1000.0, "whole_motion")    #: weight of the retrieval frame-jump term (paper Eq. 7)
    expressiveness: float = _param(1.0)            #: global scale of the transferred mouth motion
    match_distribution: bool = _param(False)       #: map each dubber curve onto the actor's range
    extrapolation: float = _param(1.5)             #: mouth weights are soft-limited to this multiple of the actor's range (0: off)
    closure_window: int = _param(3, "whole_motion")  #: Gaussian ramp, in frames, into and out of each closure
    detail_window: int = _param(5)                 #: temporal window, in frames, for detail smoothing
    feather_radius: float = _param(6.0)            #: composite feather, in pixels
    dubber_offset_s: float | None = _param(None, "new_motion")  #: where the dubber clip starts on the target timeline, in seconds; None (auto): its take's place in the dub stem, or 0 without a stem. A stem itself never moves
    length_policy: str = _param("pad_actor", "whole_motion")  #: unequal lengths: pad_actor | hold | trim
    interior_mode: str = _param("retrieved", "render")  #: mouth interior: retrieved | proxies
    interpolation: float = _param(1.0)             #: global mix of synthesised (1) and original (0) mouth
    seam_color_match: str = _param("none")         #: colour matching at the blend seam: none | mean_std | poisson
    english_dub: bool = _param(True)               #: the dub is in English (forced alignment can lead)
    motion_source: str = _param("video", "new_motion")  #: what moves the mouth (audio: the dub audio alone, always so without a dubber clip): video | audio
    max_yaw_deg: float = _param(42.0)              #: head yaw (degrees either way) beyond which the synthesis fades to the original (measured default: pipeline/footage.py)
    max_pitch_deg: float = _param(25.0)            #: head pitch (degrees either way) beyond which the synthesis fades to the original
    fade_frames: int = _param(4)                   #: frames over which the synthesis fades out before, and back in after, frames kept original
    keep_occluders: bool = _param(True)            #: a hand or microphone in front of the mouth keeps its original pixels (render/occlusion.py)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "MethodParams":
        """Build from a saved dictionary, ignoring unknown keys; raise ``ValueError`` on a bad value."""
        if not isinstance(d, dict):
            raise ValueError(f"params must be an object, got {type(d).__name__}")
        names = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in d.items() if k in names}).validated()

    def problems(self) -> list[str]:
        """One sentence per field whose value is unusable (empty when all are fine).

        Examples
        --------
        >>> MethodParams(w_m=-1.0, closure_window=0).problems()
        ['w_m must be a finite number >= 0, got -1.0']
        >>> MethodParams(feather_radius=float("nan")).problems()
        ['feather_radius must be a finite number in 0..500, got nan']
        """
        out = []
        for name, (lo, hi) in _PARAM_RANGES.items():
            v = getattr(self, name)
            if name == "dubber_offset_s" and v is None:
                continue
            ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and lo <= v <= hi
            if name in _INT_PARAMS:
                ok = ok and float(v).is_integer()
            if not ok:
                rng = f">= {lo:g}" if hi == math.inf else (f"<= {hi:g}" if lo == -math.inf else f"in {lo:g}..{hi:g}")
                out.append(f"{name} must be a finite {'whole ' if name in _INT_PARAMS else ''}number {rng}, got {v!r}")
        for name, allowed in _PARAM_CHOICES.items():
            if getattr(self, name) not in allowed:
                out.append(f"{name} must be one of {', '.join(allowed)}, got {getattr(self, name)!r}")
        for name in ("match_distribution", "english_dub", "keep_occluders"):
            if not isinstance(getattr(self, name), bool):
                out.append(f"{name} must be true or false, got {getattr(self, name)!r}")
        return out

    def validated(self) -> "MethodParams":
        """``self``, or ``ValueError`` naming every unusable field."""
        problems = self.problems()
        if problems:
            raise ValueError("; ".join(problems))
        return self


def param_effect(name: str) -> str:
    """What a change of the parameter ``name`` does (one of :data:`PARAM_EFFECTS`).

    Examples
    --------
    >>> param_effect("interior_mode"), param_effect("w_f"), param_effect("dubber_offset_s")
    ('render', 'whole_motion', 'new_motion')
    """
    for f in fields(MethodParams):
        if f.name == name:
            return f.metadata["effect"]
    raise ValueError(f"unknown method parameter {name!r}")


def change_effect(before: MethodParams, after: MethodParams) -> str | None:
    """The largest effect (:data:`PARAM_EFFECTS`) among the parameters that differ; None when none does.

    Examples
    --------
    >>> change_effect(MethodParams(), MethodParams(interior_mode="proxies", expressiveness=2.0))
    'motion'
    >>> change_effect(MethodParams(), MethodParams()) is None
    True
    """
    effects = [f.metadata["effect"] for f in fields(MethodParams) if getattr(before, f.name) != getattr(after, f.name)]
    return max(effects, key=PARAM_EFFECTS.index) if effects else None


#: Accepted range of each numeric parameter (inclusive).
_PARAM_RANGES: dict[str, tuple[float, float]] = {
    "w_b": (0.0, math.inf), "w_m": (0.0, math.inf), "w_f": (0.0, math.inf),
    "expressiveness": (0.0, 10.0), "extrapolation": (0.0, 100.0), "closure_window": (0, 100),
    "detail_window": (1, 101), "feather_radius": (0.0, 500.0), "dubber_offset_s": (-3600.0, 3600.0),
    "interpolation": (0.0, 1.0), "max_yaw_deg": (0.0, 90.0), "max_pitch_deg": (0.0, 90.0), "fade_frames": (0, 100),
}
_INT_PARAMS = ("closure_window", "detail_window", "fade_frames")
_PARAM_CHOICES: dict[str, tuple[str, ...]] = {
    "length_policy": ("pad_actor", "hold", "trim"),
    "interior_mode": ("retrieved", "proxies"),
    "seam_color_match": ("none", "mean_std", "poisson"),
    "motion_source": ("video", "audio"),
}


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


def _checked_override(d: Any) -> dict[str, Any]:
    """A saved curve override, checked to be ``{"name": str, "keys": [[frame, value], ...]}``."""
    def number(v: Any) -> bool:
        return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)

    if not isinstance(d, dict) or not isinstance(d.get("name"), str) or not isinstance(d.get("keys"), list):
        raise ValueError(f"a curve override must have a name and keys, got {str(d)[:60]}")
    for k in d["keys"]:
        if not (isinstance(k, list) and len(k) == 2 and number(k[0]) and float(k[0]).is_integer() and k[0] >= 0
                and number(k[1])):
            raise ValueError(f"the keys of the curve override {d['name']!r} must be [frame, value] pairs, got {k!r}")
    if not isinstance(d.get("interpolation", "linear"), str):
        raise ValueError(f"the interpolation of the curve override {d['name']!r} must be text")
    return d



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

def _migrate(data: dict[str, Any]) -> dict[str, Any]:
    version = data.get("schema_version")
    if not isinstance(version, int):
        raise ProjectError("no integer schema_version; it is not a VDub Studio project file")
    if version > SCHEMA_VERSION:
        raise ProjectError(
            f"project.json has schema version {version}; this VDub Studio reads up to {SCHEMA_VERSION}: update it"
        )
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


#: ``_MIGRATIONS[n]`` turns a version-n dictionary into a version-(n+1) one.
_MIGRATIONS: dict[int, Any] = {1: _v1_to_v2}


@dataclass(frozen=True)
class ProjectSnapshot:
    """The editor's choices in a project at one moment, as typed, immutable fields.

    What a worker computes from (the motion update after an edit), taken on
    the thread that edits (:meth:`Project.snapshot`), so that later edits
    cannot change it under the worker's feet.

    Attributes
    ----------
    params : MethodParams
    events : tuple of LipEvent
        Sorted by start.
    curve_overrides : tuple of dict
        Key-framed overrides in their saved layout (``{"name", "keys", "interpolation"}``).
    gains : tuple of (str, float)
        Per-curve gains, sorted by curve name (:meth:`gain_map` as a dict).
    target_face, dubber_face : int, tuple of float, or None
        The face followed in each clip (an index from the left, a pixel, or the capture's default).
    teeth_frame : int or None
        The teeth proxies' source frame (None: automatic).
    suppressed : tuple of (float, float)
        Spans (seconds) where the editor deleted a detected event.
    """

    params: MethodParams
    events: tuple[LipEvent, ...]
    curve_overrides: tuple[dict[str, Any], ...]
    gains: tuple[tuple[str, float], ...]
    target_face: int | tuple[float, float] | None = None
    dubber_face: int | tuple[float, float] | None = None
    teeth_frame: int | None = None
    suppressed: tuple[tuple[float, float], ...] = ()

    def gain_map(self) -> dict[str, float]:
        """The gains as a ``{curve: gain}`` dict (a new one each call)."""
        return dict(self.gains)


def _face(choice: Any) -> int | tuple[float, float] | None:
    if isinstance(choice, (list, tuple)):
        return (float(choice[0]), float(choice[1]))
    return None if choice is None else int(choice)


@dataclass
class Project:
    """An open project.

    Use :meth:`create` for a new one and :meth:`load` to open one. Mutating
    methods only change memory; :meth:`save` writes ``project.json``.
    """

    folder: Path
    target: MediaRef
    dubber: MediaRef | None  #: None: an audio-driven project (the stem alone drives the mouth)
    dub_audio: MediaRef | None = None
    script: str | None = None
    params: MethodParams = field(default_factory=MethodParams)
    events: list[LipEvent] = field(default_factory=list)
    curve_overrides: list[dict[str, Any]] = field(default_factory=list)
    extra: dict[str, Any] = field(default_factory=dict)
    consent: list[ConsentRecord] = field(default_factory=list)
    target_script: str | None = None  #: what the actor says in the shot (aligns the actor's own phones)

    def snapshot(self) -> ProjectSnapshot:
        """The editor's choices as they are now, immutable (see :class:`ProjectSnapshot`).

        Examples
        --------
        >>> ref = MediaRef("a.mp4", 0, "")
        >>> p = Project(Path("x.vdub"), ref, ref, extra={"gains": {"jawOpen": 1.5}, "target_face": [10, 20]})
        >>> s = p.snapshot()
        >>> s.gain_map(), s.target_face, s.teeth_frame
        ({'jawOpen': 1.5}, (10.0, 20.0), None)
        """
        ex = self.extra
        teeth = ex.get("teeth_frame")
        return ProjectSnapshot(
            params=self.params, events=tuple(self.events),
            curve_overrides=tuple(json.loads(json.dumps(d)) for d in self.curve_overrides),
            gains=tuple(sorted((str(k), float(v)) for k, v in (ex.get("gains") or {}).items())),
            target_face=_face(ex.get("target_face")), dubber_face=_face(ex.get("dubber_face")),
            teeth_frame=None if teeth is None else int(teeth),
            suppressed=tuple((float(a), float(b)) for a, b in ex.get("suppressed_events", [])))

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
            data = _migrate(data)
        except ProjectError as exc:
            raise ProjectError(f"{file}: {exc}") from None
        try:
            proj = cls._from_dict(folder, data)
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            what = f"missing {exc}" if isinstance(exc, KeyError) else str(exc)
            raise ProjectError(f"{file} is damaged ({what}); restore it from a backup") from None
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
        """The JSON document of the project."""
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
            "curve_overrides": list(self.curve_overrides),
            "extra": dict(self.extra),
            "consent": [r.to_dict() for r in self.consent],
        }

    @classmethod
    def _from_dict(cls, folder: Path, data: dict[str, Any]) -> "Project":
        media = _typed(data, "media", dict)
        script = data.get("script")
        if script is not None and not isinstance(script, str):
            raise ValueError("script must be text")
        target_script = data.get("target_script")
        if target_script is not None and not isinstance(target_script, str):
            raise ValueError("target_script must be text")
        if not media.get("dubber") and not media.get("dub_audio"):
            raise ValueError("the project has neither a dubber clip nor a dub audio file")
        events = [LipEvent.from_dict(_typed({"event": e}, "event", dict)) for e in _typed(data, "events", list, [])]
        return cls(
            folder=folder,
            target=MediaRef.from_dict(_typed(media, "target", dict)),
            dubber=MediaRef.from_dict(_typed(media, "dubber", dict)) if media.get("dubber") else None,
            dub_audio=MediaRef.from_dict(_typed(media, "dub_audio", dict)) if media.get("dub_audio") else None,
            script=script,
            params=MethodParams.from_dict(_typed(data, "params", dict, {})),
            events=events,
            curve_overrides=[_checked_override(d) for d in _typed(data, "curve_overrides", list, [])],
            extra=dict(_typed(data, "extra", dict, {})),
            consent=[ConsentRecord.from_dict(r) for r in _typed(data, "consent", list, [])],
            target_script=target_script,
        )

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
            return replace(ref, path=rel)

        new = replace(self, folder=folder, target=rebase(self.target), dubber=rebase(self.dubber),
                      dub_audio=rebase(self.dub_audio), events=list(self.events),
                      curve_overrides=list(self.curve_overrides), extra=dict(self.extra),
                      consent=list(self.consent))
        # the tracks and the stage cache come along, so the copy needs no re-analysis
        for src, dst in ((self.arrays_dir, new.arrays_dir), (self.cache_dir, new.cache_dir)):
            if src.is_dir():
                dst.mkdir(parents=True, exist_ok=True)
                for f in src.iterdir():
                    if f.is_file():
                        shutil.copy2(f, dst / f.name)
        new.save()
        return new
