"""Atomic file writes: write to a temporary name beside the target, then rename."""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

from vdub_studio.core.safety import CreatedPaths, OutputError, part_name, remove_stale_parts


def _umask() -> int:
    """The process umask, read without changing it (Linux), else the common 022."""
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    return 0o022


@contextlib.contextmanager
def atomic_path(target: str | Path, suffix: str | None = None, *, replace: bool = True) -> Iterator[Path]:
    """Yield a temporary path beside ``target``; rename it onto ``target`` on success.

    On any exception the temporary file (and any folder made for it) is removed
    and ``target`` is untouched. Temporary files a killed run left for the same
    target are removed first (see :func:`~vdub_studio.core.safety.remove_stale_parts`).

    Parameters
    ----------
    target : path
        Final file name.
    suffix : str, optional
        Suffix of the temporary name (defaults to the target's, so that tools
        that pick a format from the extension, such as FFmpeg muxers, still work).
    replace : bool
        Whether a ``target`` that exists by the end may be replaced. With False a
        file that appeared meanwhile (another run writing the same output) is kept
        and :class:`~vdub_studio.core.safety.OutputError` says so.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> with atomic_path(d / "a.txt") as tmp:
    ...     _ = tmp.write_text("hello")
    >>> (d / "a.txt").read_text()
    'hello'
    """
    target = Path(target)
    created = CreatedPaths()
    created.mkdir(target.parent)
    sfx = target.suffix if suffix is None else suffix
    remove_stale_parts(target, f"{sfx}")
    try:
        fd, name = tempfile.mkstemp(prefix=part_name(target, sfx), suffix=f".part{sfx}", dir=target.parent)
    except BaseException:
        created.remove()
        raise
    os.close(fd)
    tmp = Path(name)
    created.add(tmp)
    try:
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; a saved file gets the usual mode
        yield tmp
        publish_file(tmp, target, replace=replace)
    except BaseException:
        created.remove()  # the temporary file, and the folders made for it
        raise


def publish_file(tmp: Path, target: Path, *, replace: bool = True) -> None:
    """Rename the finished ``tmp`` onto ``target``; without ``replace``, never over an existing file."""
    if replace:
        os.replace(tmp, target)
        return
    try:
        os.link(tmp, target)  # atomic, and fails if the name exists
    except FileExistsError:
        raise OutputError(f"{target} appeared while this run was writing it (another run?); it was kept and "
                          "nothing was written; pass --overwrite to replace it") from None
    except OSError:  # a file system without hard links: the check and the rename are as close as they get
        if target.exists():
            raise OutputError(f"{target} appeared while this run was writing it (another run?); it was kept and "
                              "nothing was written; pass --overwrite to replace it") from None
        os.replace(tmp, target)
        return
    tmp.unlink()


def atomic_write_text(target: str | Path, text: str) -> None:
    """Write ``text`` to ``target`` atomically (with an fsync before the rename)."""
    with atomic_path(target) as tmp:
        with open(tmp, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
