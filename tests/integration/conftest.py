"""Fixtures shared by the integration tests on the real clips.

``tracked(name)`` captures the face of ``testdata/video/<name>`` once and hands
back the :class:`~vdub_studio.core.performance.FaceTrack`, so that several test
modules can use the same capture without re-tracking (about 1-2 s per clip).
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from pathlib import Path

import pytest

from tests.conftest import require
from vdub_studio.core.performance import FaceTrack

ROOT = Path(__file__).resolve().parents[2]
#: Code whose change invalidates the on-disk tracks.
_CODE_DIRS = ("vdub_studio/capture", "vdub_studio/media", "vdub_studio/core")


def _code_hash() -> str:
    h = hashlib.sha256()
    for d in _CODE_DIRS:
        for p in sorted((ROOT / d).rglob("*.py")):
            h.update(p.relative_to(ROOT).as_posix().encode())
            h.update(p.read_bytes())
    return h.hexdigest()[:16]


@pytest.fixture(scope="session")
def tracked(testdata: Path, request: pytest.FixtureRequest, tmp_path_factory) -> Callable[[str], FaceTrack]:
    """``tracked(name) -> FaceTrack``: the default capture of ``testdata/video/<name>``.

    The clip is tracked with :func:`vdub_studio.capture.track_clip` and its
    default options. Results are kept in memory for the session and on disk in
    pytest's cache (``.pytest_cache/d/vdub-tracks/``, or a session temporary
    folder when the cache plugin is off), keyed by the clip's name, size and
    modification time and by a hash of the capture, media and core source code,
    so a code change re-tracks. ``pytest --cache-clear`` forces a re-track.
    A missing clip skips the test (fails under CI), as :func:`tests.conftest.require`.

    Examples
    --------
    ``def test_x(tracked): assert tracked("grid_bbaf2n.mpg").valid_fraction > 0.99``
    """
    from vdub_studio.capture import track_clip

    cache = getattr(request.config, "cache", None)
    folder = Path(cache.mkdir("vdub-tracks")) if cache is not None else tmp_path_factory.mktemp("vdub-tracks")
    code = _code_hash()
    memo: dict[str, FaceTrack] = {}

    def get(name: str) -> FaceTrack:
        if name in memo:
            return memo[name]
        clip = require(testdata / "video" / name)
        st = clip.stat()
        key = hashlib.sha256(f"{name}|{st.st_size}|{st.st_mtime_ns}|{code}".encode()).hexdigest()[:20]
        path = folder / f"{Path(name).stem}-{key}.npz"
        track = None
        if path.is_file():
            try:
                track = FaceTrack.load(path)
            except (OSError, ValueError, KeyError):
                track = None
        if track is None:
            track = track_clip(clip)
            for old in folder.glob(f"{Path(name).stem}-*.npz"):
                old.unlink(missing_ok=True)
            track.save(path)
        memo[name] = track
        return track

    return get
