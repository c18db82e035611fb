"""The Shots dock's rules without Qt: filters, the next shot to review, status changes, thumbnails, marks.

And the one write path they use: :meth:`Reel.commit_shot` changes one shot in
``reel.json`` and keeps what another writer saved meanwhile.
"""

from __future__ import annotations

import json
import re
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

from vdub_studio.core.errors import ProjectError, VdubError
from vdub_studio.core.project import MediaRef
from vdub_studio.core.reel import REEL_FILE, Reel, Shot, ShotStatus
from vdub_studio.pipeline.reel_review import (FILTERS, filter_counts, filter_shots, make_thumbnail, neighbour,
                                              next_to_review, reel_of, review_status, shot_marks, thumbnail_frame,
                                              thumbnail_path)

S = ShotStatus


def _reel(tmp_path: Path, statuses=(S.NEEDS_REVIEW, S.APPROVED, S.PENDING, S.SKIPPED, S.ANALYSED)) -> Reel:
    pic, stem = tmp_path / "pic.mp4", tmp_path / "stem.wav"
    for p in (pic, stem):
        p.write_bytes(p.name.encode())
    folder = tmp_path / "r.vdubreel"
    shots = [Shot(f"shot_{i + 1:02d}", 20 * i, 20 * i + 20, status=st,
                  skip_reason="no face in the shot" if st is S.SKIPPED else "") for i, st in enumerate(statuses)]
    return Reel(folder=folder, picture=MediaRef.of(pic, folder), stem=MediaRef.of(stem, folder), fps=Fraction(25),
                frames=20 * len(statuses), start_timecode="01:00:00:00", shots=shots)


def test_filters_pass_their_statuses_and_needs_review_means_not_yet_approved(tmp_path):
    shots = _reel(tmp_path).shots
    names = {f: [s.name for s in filter_shots(shots, f)] for f in FILTERS}
    assert names == {"all": [s.name for s in shots], "needs review": ["shot_01", "shot_05"],
                     "approved": ["shot_02"], "pending": ["shot_03"], "skipped": ["shot_04"]}
    assert filter_counts(shots) == {"all": 5, "needs review": 2, "approved": 1, "pending": 1, "skipped": 1}
    with pytest.raises(ValueError, match="filter must be one of"):
        filter_shots(shots, "done")


def test_next_to_review_goes_forward_wraps_and_never_returns_the_open_shot(tmp_path):
    shots = _reel(tmp_path).shots
    assert next_to_review(shots) == "shot_01"
    assert next_to_review(shots, "shot_01") == "shot_05"
    assert next_to_review(shots, "shot_05") == "shot_01"          # wraps
    assert next_to_review(shots, "shot_03") == "shot_05"
    alone = _reel(tmp_path, (S.APPROVED, S.NEEDS_REVIEW, S.SKIPPED)).shots
    assert next_to_review(alone, "shot_02") is None                 # the only one is open
    assert neighbour(shots, "shot_03", 1) == "shot_05"              # the skipped shot is passed over
    assert neighbour(shots, "shot_01", -1) is None and neighbour(shots, None, -1) == "shot_05"


def test_review_status_allows_what_a_reviewer_can_do_and_says_why_not(tmp_path):
    reel = _reel(tmp_path)
    assert review_status(reel.shot("shot_01"), "approve") is S.APPROVED
    assert review_status(reel.shot("shot_05"), "approve") is S.APPROVED
    assert review_status(reel.shot("shot_02"), "needs review") is S.NEEDS_REVIEW
    for name, action, words in (("shot_03", "approve", "not analysed yet: analyse it first"),
                                ("shot_04", "approve", "it is skipped (no face in the shot)"),
                                ("shot_02", "approve", "approved already"),
                                ("shot_03", "needs review", "not analysed yet")):
        with pytest.raises(VdubError, match=re.escape(words)):
            review_status(reel.shot(name), action)


def test_commit_shot_changes_one_shot_and_keeps_what_another_writer_saved(tmp_path):
    reel = _reel(tmp_path)
    reel.save()
    other = Reel.load(reel.folder)                       # another writer: a batch's driver
    other.commit_shot("shot_03", status=S.ANALYSED, error="")
    before = json.loads((reel.folder / REEL_FILE).read_text())
    shot = reel.commit_shot("shot_01", status=S.APPROVED)   # this object still thinks shot_03 is pending
    after = json.loads((reel.folder / REEL_FILE).read_text())
    assert shot.status is S.APPROVED and after["shots"][0]["status"] == "approved"
    assert after["shots"][2]["status"] == "analysed"     # the other writer's change stayed
    before["shots"][0]["status"] = "approved"
    assert after == before                               # nothing else was rewritten
    assert reel.shot("shot_03").status is S.ANALYSED     # and this object now holds what the file holds
    assert sorted(p.name for p in reel.folder.iterdir()) == ["cache", REEL_FILE]   # the disposable cache: the lock
    assert [p.name for p in (reel.folder / "cache").iterdir()] == ["reel.json.lock"]
    with pytest.raises(KeyError):
        reel.commit_shot("shot_09", status=S.APPROVED)
    (reel.folder / REEL_FILE).write_text("{damaged")
    with pytest.raises(ProjectError, match="damaged"):
        reel.commit_shot("shot_01", status=S.NEEDS_REVIEW)
    assert (reel.folder / REEL_FILE).read_text() == "{damaged"   # a damaged file is not overwritten


def _commit_notes(folder: str, shot: str, prefix: str, times: int, start=None) -> None:
    reel = Reel.load(Path(folder))
    if start is not None:
        start.wait(60)                     # all writers begin together
    for i in range(times):
        reel.commit_shot(shot, notes=f"{prefix}{i}")


def test_commits_from_two_processes_never_lose_each_other(tmp_path):
    """The editor and its batch child write reel.json at the same time: every change of each stays."""
    import multiprocessing

    reel = _reel(tmp_path)
    reel.save()
    ctx = multiprocessing.get_context("spawn")
    start = ctx.Barrier(3)
    procs = [ctx.Process(target=_commit_notes, args=(str(reel.folder), shot, prefix, 60, start))
             for shot, prefix in (("shot_01", "a"), ("shot_02", "b"))]
    for p in procs:
        p.start()
    try:
        _commit_notes(str(reel.folder), "shot_03", "c", 60, start)   # and this process, a third writer
    finally:
        for p in procs:
            p.join(timeout=120)
            if p.exitcode is None:
                p.kill()
    assert [p.exitcode for p in procs] == [0, 0]
    final = Reel.load(reel.folder)
    assert [final.shot(n).notes for n in ("shot_01", "shot_02", "shot_03")] == ["a59", "b59", "c59"]
    assert [s.status for s in final.shots] == [s.status for s in reel.shots]


def test_a_commit_waits_for_another_process_and_then_says_so(tmp_path, monkeypatch):
    import filelock

    from vdub_studio.core import reel as reel_module

    reel = _reel(tmp_path)
    reel.save()
    before = (reel.folder / REEL_FILE).read_text()
    monkeypatch.setattr(reel_module, "COMMIT_LOCK_TIMEOUT_S", 0.2)
    other = filelock.FileLock(reel.folder / reel_module.COMMIT_LOCK_FILE, thread_local=False)
    with other:                                                      # another program holds it
        import threading

        failed = []
        t = threading.Thread(target=lambda: failed.append(_try(reel)))
        t.start()
        t.join(10)
    assert failed and "stays locked by another program" in failed[0]
    assert (reel.folder / REEL_FILE).read_text() == before


def _try(reel: Reel) -> str:
    try:
        reel.commit_shot("shot_01", status=S.APPROVED)
    except ProjectError as exc:
        return str(exc)
    return ""


def test_thumbnail_is_the_middle_frame_cached_by_what_it_shows(tmp_path):
    from vdub_studio.media import VideoWriter
    from vdub_studio.media.lossless import copy_range_lossless

    reel = _reel(tmp_path, (S.PENDING,))
    shot = reel.shots[0]
    src = tmp_path / "src.mp4"
    with VideoWriter(src, fps=25, width=64, height=48) as w:   # each frame its own grey
        for k in range(shot.frames):
            w.write(np.full((48, 64, 3), 10 * k, np.uint8))
    clip = copy_range_lossless(src, reel.shot_clip(shot), 0, shot.frames)   # as reel new copies a shot
    assert thumbnail_frame(shot) == 10
    path = make_thumbnail(reel, shot, width=32)
    assert path == thumbnail_path(reel, shot, width=32) and path.parent == reel.folder / "cache" / "thumbnails"
    import cv2

    img = cv2.imread(str(path))
    assert img.shape == (24, 32, 3) and abs(int(img.mean()) - 100) <= 2      # frame 10, not frame 0
    mtime = path.stat().st_mtime_ns
    assert make_thumbnail(reel, shot, width=32) == path and path.stat().st_mtime_ns == mtime   # read, not made
    keep = path.parent / "mine.png"
    keep.write_bytes(b"not the program's")
    moved = Reel(**{**reel.__dict__, "shots": [Shot("shot_01", 0, 18)]})
    new = make_thumbnail(moved, moved.shots[0], width=32)                    # the shot changed: a new key
    assert new != path and not path.exists() and keep.exists()              # its old thumbnail went, nothing else
    assert clip.is_file()


def test_shot_marks_and_the_reel_of_a_shot_project(tmp_path):
    reel = _reel(tmp_path)
    shot = reel.shot("shot_02")
    marks = shot_marks(shot, reel, cuts=[0, 8, 20, 25])       # only the cut inside the shot
    assert [(m.kind, round(m.seconds, 3), m.label) for m in marks] == [
        ("in", 0.0, "shot_02 in 01:00:00:20"), ("cut", 0.32, "cut at 01:00:01:03"), ("out", 0.8, "out 01:00:01:15")]
    reel.save()
    (reel.folder / "shots" / "shot_02.vdub").mkdir(parents=True)
    assert reel_of(reel.folder / "shots" / "shot_02.vdub") == reel.folder
    assert reel_of(tmp_path / "elsewhere.vdub") is None
