"""The export's overlapped decode, render and encode: the same frames as one thread would write, and cancel stops it.

``render_project`` decodes on one thread, renders on the caller's and encodes
on a third (bounded queues, ``pipeline/streams.py``). These tests render the
GRID pair both ways into ProRes (an intra-frame, deterministic encoder) and
compare every decoded sample, then cancel an export half-way over a file of the
user's.
"""

from __future__ import annotations

import threading
import time

import av
import numpy as np
import pytest

from tests.conftest import require
from vdub_studio.core.errors import Cancelled
from vdub_studio.core.progress import Progress
from vdub_studio.core.project import Project
from vdub_studio.media import VideoWriter, planes, probe
from vdub_studio.media.decode import iter_video_frames
from vdub_studio.pipeline.dub import analyse, build_renderer, output_timecode, render_project
from vdub_studio.pipeline.frame_edit import render_into

pytestmark = [pytest.mark.integration, pytest.mark.slow]


@pytest.fixture(scope="module")
def grid(testdata, tmp_path_factory):
    target = require(testdata / "video" / "grid_bbaf2n.mpg")
    dubber = require(testdata / "video" / "grid_pwij3p.mpg")
    proj = Project.create(tmp_path_factory.mktemp("overlap") / "g.vdub", target, dubber,
                          script="place white in j three please")
    res = analyse(proj)
    renderer = build_renderer(proj, target=res["target_track"], motion=res["motion"])
    yield proj, renderer
    renderer.close()


def _decoded(path) -> list[list[np.ndarray]]:
    with av.open(str(path)) as c:
        return [[p.copy() for p in planes.plane_arrays(f)] for f in c.decode(video=0)]


def test_the_overlapped_export_writes_the_frames_a_single_thread_writes(grid, tmp_path):
    proj, renderer = grid
    overlapped = tmp_path / "overlapped.mov"
    n = render_project(proj, overlapped, fmt="prores", renderer=renderer, provenance=False)
    info = probe(proj.target_path())
    serial = tmp_path / "serial.mov"
    renderer.prepare()
    with VideoWriter(serial, fps=info.fps, width=info.width, height=info.height, format="prores",
                     colour=info.colour, timecode=output_timecode(proj, 0)) as writer:
        for t, frame in iter_video_frames(proj.target_path()):
            render_into(renderer, t, frame)
            writer.write_frame(frame)
    a, b = _decoded(overlapped), _decoded(serial)
    assert n == len(a) == len(b) == info.timeline_frames
    changed = 0
    for fa, fb in zip(a, b):
        for pa, pb in zip(fa, fb):
            np.testing.assert_array_equal(pa, pb)
    # and the mouth was rendered (the comparison is not of two plain transcodes)
    plain = tmp_path / "plain.mov"
    render_project(proj, plain, fmt="prores", passthrough=True, provenance=False)
    for fa, fp in zip(a, _decoded(plain)):
        changed += not np.array_equal(fa[0], fp[0])
    assert changed > 10


def test_cancel_stops_the_overlapped_export_promptly_and_keeps_the_users_file(grid, tmp_path):
    proj, renderer = grid
    out = tmp_path / "mine.mov"
    out.write_bytes(b"the user's own file")
    asked: list[float] = []

    def report(fraction: float, message: str) -> None:
        if fraction > 0.3 and not asked:
            asked.append(time.perf_counter())
            progress.cancel()

    progress = Progress(report)
    with pytest.raises(Cancelled):
        render_project(proj, out, fmt="prores", renderer=renderer, provenance=False, progress=progress)
    stopped = time.perf_counter()
    assert asked and stopped - asked[0] < 3.0  # a few frames in flight, not the rest of the shot
    assert out.read_bytes() == b"the user's own file"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine.mov"]  # no partial file beside it
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline and any(t.name in ("vdub-prefetch", "vdub-sink", "vdub-prepare") for t in threading.enumerate()):
        time.sleep(0.05)
    assert not any(t.name in ("vdub-prefetch", "vdub-sink", "vdub-prepare") for t in threading.enumerate())
