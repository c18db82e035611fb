"""Content-addressed cache of stage results.

A stage result is stored under a key made from the stage name, the stage
version, the content hashes of its inputs and its parameters. Changing any
of them gives a new key, so a stale result is never reused, and unchanged
work is never recomputed. Results are written atomically; arrays come back
read-only so that threads can share them.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, is_dataclass
from pathlib import Path
from typing import Any

import numpy as np

from vdub_studio.core.atomic import atomic_path


def _canon(value: Any) -> Any:
    if is_dataclass(value) and not isinstance(value, type):
        return _canon(asdict(value))
    if isinstance(value, dict):
        return {str(k): _canon(v) for k, v in sorted(value.items(), key=lambda kv: str(kv[0]))}
    if isinstance(value, (list, tuple)):
        return [_canon(v) for v in value]
    if isinstance(value, np.ndarray):
        return hashlib.sha256(np.ascontiguousarray(value).tobytes()).hexdigest() + str(value.shape) + str(value.dtype)
    if isinstance(value, Path):
        return value.as_posix()
    if isinstance(value, float):
        return repr(value)
    return value


def stage_key(stage: str, version: int, *, inputs: Any = (), params: Any = None) -> str:
    """A stable hex key for one run of ``stage``.

    Parameters
    ----------
    stage : str
        Stage name, e.g. ``"track_faces"``.
    version : int
        Bumped whenever the stage's output for the same input changes.
    inputs : object
        Content hashes (strings) or arrays identifying the inputs.
    params : object
        JSON-able parameters (dataclasses and dicts are accepted).

    Examples
    --------
    >>> stage_key("s", 1, inputs=["abc"], params={"a": 1}) == stage_key("s", 1, inputs=["abc"], params={"a": 1})
    True
    >>> stage_key("s", 1, params={"a": 1}) == stage_key("s", 2, params={"a": 1})
    False
    """
    doc = json.dumps({"stage": stage, "version": version, "inputs": _canon(inputs), "params": _canon(params)},
                     sort_keys=True, default=str)
    return f"{stage}-{hashlib.sha256(doc.encode()).hexdigest()[:20]}"


class StageCache:
    """Stage results stored as ``.npz`` files in a folder (a project's ``cache/``).

    Parameters
    ----------
    folder : path
        Where results live; created on first write.
    """

    def __init__(self, folder: str | Path) -> None:
        self.folder = Path(folder)

    def path(self, key: str) -> Path:
        """File holding the result of ``key``."""
        return self.folder / f"{key}.npz"

    def has(self, key: str) -> bool:
        """Whether a result for ``key`` exists."""
        return self.path(key).is_file()

    def get(self, key: str) -> dict[str, np.ndarray] | None:
        """The arrays stored under ``key``, read-only, or None when absent or unreadable."""
        p = self.path(key)
        if not p.is_file():
            return None
        try:
            with np.load(p, allow_pickle=False) as z:
                out = {k: z[k] for k in z.files}
        except Exception:  # truncated or damaged (BadZipFile, EOFError, ...): a disposable result, recomputed
            p.unlink(missing_ok=True)
            return None
        for a in out.values():
            a.setflags(write=False)
        return out

    def put(self, key: str, arrays: dict[str, np.ndarray]) -> bool:
        """Store ``arrays`` under ``key`` (atomically); return whether it was stored.

        The cache is disposable: a folder that cannot be written (read-only, disk
        full) leaves the result uncached, the work goes on, and nothing half-written stays.
        """
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            with atomic_path(self.path(key)) as tmp:
                with open(tmp, "wb") as fh:
                    np.savez(fh, **arrays)
        except OSError:
            return False
        return True

    def drop(self, key: str) -> None:
        """Forget the result stored under ``key`` (a damaged one, to be computed again)."""
        self.path(key).unlink(missing_ok=True)

    def clear(self) -> int:
        """Delete every cached result; return how many files were removed."""
        n = 0
        if self.folder.is_dir():
            for f in self.folder.glob("*.npz"):
                f.unlink(missing_ok=True)
                n += 1
        return n
