"""What a command may touch: every output checked before any work, and a ledger of what a run created.

The rule (``docs/safety.md``): VDub Studio deletes only what it created in
this run, and replaces only a file it was told to write. Two pieces make that
a property of the code rather than of each command:

- :func:`check_outputs` refuses, before any work, every output that is one of
  the command's inputs, a part of a project it reads, an ancestor folder of
  either, another output of the same command, an existing file (unless the
  caller says it may be replaced), or a folder with other content (a PNG
  sequence goes into a new or empty folder).
- :class:`CreatedPaths` records every folder and file a run creates; on
  failure or cancel :meth:`CreatedPaths.remove` deletes exactly those, and
  nothing that existed before the run.

Temporary names (``.NAME.PID-XXXX.part``) carry the writing process's id, so
that the next run of the same output can remove the ones a killed run left
(:func:`remove_stale_parts`) without touching a concurrent run's.
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import stat
import tempfile
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from vdub_studio.core.errors import VdubError

#: Longest file name (one path component) in bytes on the file systems we write to.
NAME_MAX = 255
#: Longest path in bytes.
PATH_MAX = 4096
#: Entries of a project folder that belong to the project (never an output).
PROJECT_ENTRIES = ("project.json", "autosave.json", "arrays", "cache")
#: The only names an image sequence folder (PNG or OpenEXR) holds (frames, audio, provenance
#: sidecar): the only content a new sequence may replace.
PNG_SEQUENCE_NAME = re.compile(r"^(frame_\d{6}\.(png|exr)|audio\.wav|manifest\.c2pa|manifest\.json)$")
#: The picture formats a shot is written in (``media.encode`` writes them): H.264 MP4, ProRes 422 HQ,
#: ProRes 4444, DNxHR HQX (both in MOV), an 8-bit and a 16-bit PNG sequence, a half-float OpenEXR sequence.
FORMATS = ("mp4", "prores", "prores4444", "dnxhr", "png", "png16", "exr")
#: The formats written as a folder of numbered images (plus the audio as WAV).
SEQUENCE_FORMATS = ("png", "png16", "exr")


class OutputError(VdubError):
    """An output would overwrite or delete something the user owns, or cannot be written."""


@dataclass(frozen=True)
class Output:
    """One path a command is about to write.

    Parameters
    ----------
    path : Path
        Where it goes.
    label : str
        How the user named it (``"-o"``, ``"--review"``, ``"--export"``), for messages.
    folder : bool
        A folder (a PNG sequence) rather than a file.
    suffixes : tuple of str, optional
        Accepted suffixes (lower case, with the dot; ``""`` for none); None accepts any.
    """

    path: Path
    label: str = "output"
    folder: bool = False
    suffixes: tuple[str, ...] | None = None


def _real(p: Path) -> Path:
    """``p`` made absolute with symlinks resolved as far as it exists."""
    try:
        return Path(os.path.realpath(p))
    except (OSError, ValueError):
        return Path(os.path.abspath(p))


def same_path(a: str | os.PathLike, b: str | os.PathLike) -> bool:
    """Whether ``a`` and ``b`` name the same file or folder (resolved paths, or one inode).

    Examples
    --------
    >>> same_path("/tmp/x/../y", "/tmp/y")
    True
    """
    a, b = Path(a), Path(b)
    if _real(a) == _real(b):
        return True
    try:
        return a.samefile(b)
    except (OSError, ValueError):
        return False


def is_within(path: str | os.PathLike, folder: str | os.PathLike) -> bool:
    """Whether ``path`` is ``folder`` or lies inside it (resolved).

    Examples
    --------
    >>> is_within("/a/b/c", "/a/b"), is_within("/a/bc", "/a/b")
    (True, False)
    """
    p, f = _real(Path(path)), _real(Path(folder))
    return p == f or f in p.parents


def check_name_length(path: str | os.PathLike, what: str = "output") -> None:
    """Raise :class:`OutputError` if a component of ``path`` or the path itself is too long to create."""
    p = Path(path)
    for part in p.parts:
        if len(os.fsencode(part)) > NAME_MAX:
            raise OutputError(f"cannot write {what} {_short(p)}: the name {_short(Path(part))} is longer than "
                              f"{NAME_MAX} bytes; choose a shorter name")
    if len(os.fsencode(str(_real(p)))) > PATH_MAX:
        raise OutputError(f"cannot write {what}: its path is longer than {PATH_MAX} bytes")


def _short(p: Path, n: int = 60) -> str:
    s = str(p)
    return s if len(s) <= n else s[: n // 2] + "..." + s[-n // 2:]


def _is_sequence_folder(folder: Path) -> bool:
    """Whether ``folder`` holds an earlier PNG sequence (frames, and nothing but the names of one)."""
    try:
        entries = list(folder.iterdir())
    except OSError:
        return False
    return (any(e.name.startswith("frame_") for e in entries)
            and all(e.is_file() and PNG_SEQUENCE_NAME.match(e.name) for e in entries))


def _check_writable_parent(out: Output) -> None:
    for anc in (out.path.parent, *out.path.parent.parents):
        if anc.exists():
            if not anc.is_dir():
                raise OutputError(f"cannot write {out.path}: {anc} is not a folder")
            try:  # os.access says yes to root everywhere; a real file tells the truth
                with tempfile.TemporaryFile(dir=anc):
                    pass
            except OSError as exc:
                raise OutputError(f"cannot write {out.path}: folder {anc} is not writable "
                                  f"({exc.strerror or exc})") from None
            return


def check_outputs(
    outputs: Sequence[Output],
    *,
    inputs: Iterable[tuple[str, str | os.PathLike | None]] = (),
    projects: Iterable[str | os.PathLike] = (),
    overwrite: bool = False,
) -> None:
    """Refuse, before any work, every output that would destroy something the user owns.

    Parameters
    ----------
    outputs : sequence of Output
        Everything the command is about to write.
    inputs : iterable of (role, path)
        Files the command reads (``None`` paths are skipped): no output may be one of
        them, nor a folder that holds one.
    projects : iterable of path
        Project folders the command reads or updates: no output may be the folder, one
        of its own entries (:data:`PROJECT_ENTRIES`) or a folder that holds it.
    overwrite : bool
        An existing output *file* may be replaced (the command line's ``--overwrite``,
        or the editor after asking). A folder is replaced only when it holds nothing but
        a PNG sequence; a folder with other content is never an output.

    Raises
    ------
    OutputError
        With one sentence naming the output and what to do instead.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> clip = d / "shot.mp4"; _ = clip.write_bytes(b"x")
    >>> check_outputs([Output(clip, "-o")], inputs=[("target", clip)])
    Traceback (most recent call last):
    ...
    vdub_studio.core.safety.OutputError: cannot write -o ...shot.mp4: it is the target; choose another output
    """
    outputs = [Output(Path(o.path), o.label, o.folder, o.suffixes) for o in outputs]
    inputs = [(role, Path(p)) for role, p in inputs if p is not None]
    projects = [Path(p) for p in projects]
    for out in outputs:
        p, name = out.path, f"{out.label} {out.path}"
        check_name_length(p, out.label)
        check_not_source(out, inputs=inputs, projects=projects)
        if out.suffixes is not None and p.suffix.lower() not in out.suffixes:
            shown = ", ".join(s or "no suffix" for s in out.suffixes)
            raise OutputError(f"cannot write {name}: {p.suffix or 'no suffix'} is not a format this command "
                              f"writes; use {shown}")
        try:
            st = os.stat(p)
        except (FileNotFoundError, NotADirectoryError):  # the parent check below says which part is wrong
            st = None
        except OSError as exc:
            raise OutputError(f"cannot write {name}: {exc.strerror or exc}") from None
        if st is not None:
            if out.folder:
                if not stat.S_ISDIR(st.st_mode):
                    raise OutputError(f"cannot write a PNG sequence to {p}: it is a file, not a folder")
                empty = not any(p.iterdir())
                if not empty and not (overwrite and _is_sequence_folder(p)):
                    if _is_sequence_folder(p):
                        raise OutputError(f"cannot write {name}: it already holds a PNG sequence; pass --overwrite "
                                          "to replace it, or choose a new folder")
                    raise OutputError(f"cannot write {name}: the folder holds other files; a PNG sequence goes "
                                      "into a new or empty folder")
            elif stat.S_ISDIR(st.st_mode):
                raise OutputError(f"cannot write {name}: it is a folder")
            elif not stat.S_ISREG(st.st_mode):
                raise OutputError(f"cannot write {name}: it is not a regular file (a pipe or a device)")
            elif not overwrite:
                raise OutputError(f"{p} already exists; pass --overwrite to replace it, or choose another name")
        _check_writable_parent(out)
    for i, a in enumerate(outputs):
        for b in outputs[i + 1:]:
            if same_path(a.path, b.path) or (a.folder and is_within(b.path, a.path)) or (
                    b.folder and is_within(a.path, b.path)):
                raise OutputError(f"{a.label} and {b.label} name the same place ({b.path}); give each its own")


def check_not_source(
    out: Output,
    *,
    inputs: Iterable[tuple[str, str | os.PathLike | None]] = (),
    projects: Iterable[str | os.PathLike] = (),
) -> None:
    """Raise :class:`OutputError` if ``out`` is, or holds, an input or a project's own file.

    The part of :func:`check_outputs` about what the output must never be; it
    does not look at whether the output exists.
    """
    p, name = Path(out.path), f"{out.label} {out.path}"
    for role, src in inputs:
        if src is None:
            continue
        src = Path(src)
        if same_path(p, src):
            raise OutputError(f"cannot write {name}: it is the {role}; choose another output")
        if is_within(src, p):
            raise OutputError(f"cannot write {name}: it holds the {role} ({src.name}); choose a new folder")
    for proj in projects:
        proj = Path(proj)
        if is_within(proj, p):
            raise OutputError(f"cannot write {name}: it is or holds the project {proj.name}; choose another output")
        for entry in PROJECT_ENTRIES:
            if is_within(p, proj / entry):
                raise OutputError(f"cannot write {name}: it is part of the project {proj.name}; "
                                  "choose another output")


def read_text_input(path: str | os.PathLike, what: str) -> str:
    """Read a UTF-8 text input (a script, a TextGrid): a file, a pipe or a process substitution.

    Raises
    ------
    VdubError
        If it is missing, a folder, unreadable or not UTF-8 text.
    """
    p = Path(path)
    if not p.exists():
        raise VdubError(f"{what} not found: {p}")
    if p.is_dir():
        raise VdubError(f"{what} {p} is a folder, not a text file")
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise VdubError(f"cannot read {what} {p}: {exc.strerror or exc}") from None
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise VdubError(f"{what} {p} is not UTF-8 text (byte {exc.start}); save it as UTF-8") from None


# ------------------------------------------------------------------ temporary names


def part_name(target: Path, suffix: str = "") -> str:
    """Prefix of a temporary name for ``target``, kept within :data:`NAME_MAX` bytes.

    The name is ``.STEM.PID-`` (mkstemp appends random letters, ``.part`` and
    ``suffix``); a long stem is shortened so the whole stays a valid name.
    """
    stem = target.stem if suffix else target.name
    room = NAME_MAX - len(f"..{os.getpid()}-XXXXXXXX.part{suffix}".encode())
    raw = os.fsencode(stem)
    if len(raw) > room:
        stem = raw[:room].decode("utf-8", "ignore")
    return f".{stem}.{os.getpid()}-"


_PART = re.compile(r"^\.(?P<stem>.*)\.(?P<pid>\d+)-[A-Za-z0-9_]+\.part(?P<sfx>.*)$")


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def remove_stale_parts(target: Path, suffix: str = "") -> list[Path]:
    """Remove the temporary files of ``target`` that a killed run left; return them.

    Only names this module makes for the same target (see :func:`part_name`)
    whose writing process no longer runs are removed.
    """
    target = Path(target)
    prefix = part_name(target, suffix)
    stem = prefix[1: prefix.rfind(".", 0, len(prefix) - 1)]  # ".STEM.PID-" -> "STEM"
    removed: list[Path] = []
    try:
        entries = list(target.parent.iterdir())
    except OSError:
        return removed
    for e in entries:
        m = _PART.match(e.name)
        if not m or m.group("stem") != stem or m.group("sfx") != suffix or _alive(int(m.group("pid"))):
            continue
        with contextlib.suppress(OSError):
            if e.is_dir() and not e.is_symlink():
                shutil.rmtree(e)
            else:
                e.unlink()
            removed.append(e)
    return removed


# ------------------------------------------------------------------ the ledger


class CreatedPaths:
    """The folders and files one run created, so that a failed run removes exactly those.

    Three kinds of record, each removed its own way:

    - a file (:meth:`add`): unlinked;
    - a folder made by :meth:`mkdir`: removed only if it is empty by then, so that
      anything another run or the user put in it meanwhile stays;
    - a tree the program owns whole (:meth:`add_tree`, such as a new project's
      ``arrays/`` and ``cache/``): removed with its content.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> ledger = CreatedPaths()
    >>> _ = ledger.mkdir(d / "a" / "b")
    >>> (d / "a" / "theirs.txt").write_text("put there meanwhile") and None
    >>> ledger.remove()
    >>> sorted(p.name for p in (d / "a").iterdir())
    ['theirs.txt']
    """

    def __init__(self) -> None:
        self._records: list[tuple[str, Path]] = []

    def __contains__(self, path: object) -> bool:
        if not isinstance(path, (str, os.PathLike)):
            return False
        return any(same_path(path, p) for _, p in self._records)

    @property
    def paths(self) -> tuple[Path, ...]:
        """What was recorded, oldest first."""
        return tuple(p for _, p in self._records)

    def mkdir(self, folder: str | os.PathLike) -> Path:
        """Create ``folder`` and its missing parents, recording each one created."""
        folder = Path(folder)
        missing = [a for a in (folder, *folder.parents) if not a.exists()]
        for a in reversed(missing):
            try:
                a.mkdir()
            except FileExistsError:
                continue
            except OSError as exc:
                raise OutputError(f"cannot create the folder {a}: {exc.strerror or exc}") from None
            self._records.append(("dir", a))
        return folder

    def add(self, path: str | os.PathLike) -> None:
        """Record a file (or an empty folder) that this run has just created."""
        self._records.append(("file", Path(path)))

    def add_tree(self, path: str | os.PathLike) -> None:
        """Record a folder this run created whose whole content is the program's own."""
        self._records.append(("tree", Path(path)))

    def add_new_entries(self, folder: str | os.PathLike, before: Iterable[str] = ()) -> None:
        """Record, as the program's own trees, the entries of ``folder`` not named in ``before``.

        For a folder only this run writes into (a shot folder of ``--cuts split``);
        call it at the moment of clean-up, with the names listed before the run.
        """
        old = set(before)
        with contextlib.suppress(OSError):
            for e in sorted(Path(folder).iterdir()):
                if e.name not in old:
                    self._records.append(("tree", e))

    def add_project_entries(self, folder: str | os.PathLike, before: Iterable[str] = ()) -> None:
        """Record the entries of a project folder (:data:`PROJECT_ENTRIES`) this run will create.

        Entries named in ``before`` (listed before the run) are left alone; the
        others are removed on failure even when they appear only later in the run.
        """
        old = set(before)
        for name in PROJECT_ENTRIES:
            if name not in old:
                self._records.append(("entry", Path(folder) / name))

    def remove(self) -> None:
        """Delete what was recorded, newest first; never anything else.

        Errors are ignored, so that clean-up never hides the error that caused it.
        """
        for kind, p in reversed(self._records):
            with contextlib.suppress(OSError):
                if kind == "dir":
                    p.rmdir()  # only when empty: what others put there stays
                elif p.is_dir() and not p.is_symlink():
                    if kind == "file":
                        p.rmdir()
                    else:
                        shutil.rmtree(p)
                elif p.exists() or p.is_symlink():
                    p.unlink()
        self._records.clear()

    def forget(self) -> None:
        """Keep everything (the run succeeded)."""
        self._records.clear()
