"""The Qt-free editing session on small clips made here."""

from __future__ import annotations

from fractions import Fraction
import threading

import numpy as np
import pytest

from vdub_studio.core.commands import AddEventCommand, MoveBoundaryCommand
from vdub_studio.core.errors import Cancelled
from vdub_studio.core.events import LipEvent
from vdub_studio.core.project import Project
from vdub_studio.media import VideoWriter, probe
from vdub_studio.pipeline.session import Session


def _clip(path, frames=30, audio=True):
    snd = (0.2 * np.sin(np.arange(16000 * frames // 25) * 0.03)).astype(np.float32)
    with VideoWriter(path, fps=Fraction(25), width=64, height=48, audio=(snd, 16000) if audio else None) as w:
        for i in range(frames):
            w.write(np.full((48, 64, 3), 8 * i % 256, np.uint8))
    return path


@pytest.fixture
def session(tmp_path):
    a, b = _clip(tmp_path / "a.mp4"), _clip(tmp_path / "b.mp4")
    proj = Project.create(tmp_path / "s.vdub", a, b)
    s = Session(proj)
    yield s
    s.close()


def test_session_exposes_media(session):
    assert session.timebase.n_frames == 30 and session.timebase.fps == 25
    assert not session.analysed
    f = session.source_frame("target", 10)
    assert f.shape == (48, 64, 3) and abs(int(f.mean()) - 80) <= 3
    audio, rate = session.dub_audio(16000)
    assert rate == 16000 and abs(len(audio) - 16000 * 30 // 25) < 400


def test_edits_invalidate_only_touched_previews(session):
    for t in (0, 5, 25, 29):
        session.composite_frame(t)
    ev = LipEvent(0.2, 0.3)  # frames 5..7 plus the ramps
    changed = session.apply(AddEventCommand(ev))
    assert 5 in changed and 29 not in changed
    cached = set(session._previews)
    assert 29 in cached and 25 in cached and 5 not in cached
    assert session.project.events == (ev,)
    session.revert(AddEventCommand(ev))
    assert session.project.events == ()


def test_cancel_before_render(session):
    ev = threading.Event()
    ev.set()
    with pytest.raises(Cancelled):
        session.composite_frame(3, cancel=ev)


def test_boundary_moves_are_separate_edits(session):
    ev = LipEvent(0.2, 0.4)
    session.apply(AddEventCommand(ev))
    first, second = MoveBoundaryCommand(ev.id, "end", 0.5), MoveBoundaryCommand(ev.id, "end", 0.6)
    session.apply(first)
    assert not first.merge_with(second)
    session.apply(second)
    assert session.project.events[0].end == pytest.approx(0.6)
    session.revert(second)
    assert session.project.events[0].end == pytest.approx(0.5)
    session.revert(first)
    assert session.project.events[0].end == pytest.approx(0.4)


def test_export_writes_whole_shot(session, tmp_path):
    out = tmp_path / "out.mp4"
    assert session.export(out) == 30
    assert probe(out).n_frames == 30


def test_export_refuses_to_overwrite_an_input(session, tmp_path):
    from vdub_studio.core.errors import VdubError

    target = session.project.target_path()
    before = target.read_bytes()
    for out, fmt in ((target, "mp4"), (tmp_path / "b.mp4", "review"), (tmp_path / "sub" / ".." / "a.mp4", "prores")):
        with pytest.raises(VdubError, match="it is the (target|dubber) clip"):
            session.export(out, fmt)
    link = tmp_path / "hard.mp4"  # another name for the same file
    link.hardlink_to(target)
    with pytest.raises(VdubError, match="target clip"):
        session.export(link)
    assert target.read_bytes() == before


def test_render_project_and_cli_checks_refuse_an_input(session, tmp_path):
    from vdub_studio.core.safety import OutputError
    from vdub_studio.pipeline.dub import check_output_writable, render_project

    with pytest.raises(OutputError, match="dubber clip"):
        render_project(session.project, session.project.dubber_path())
    with pytest.raises(OutputError, match="target clip"):
        check_output_writable(tmp_path / "a.mp4", "mp4", [("target clip", tmp_path / "a.mp4")])
    check_output_writable(tmp_path / "a_dub.mp4", "mp4", session.project)  # another name is fine


def test_the_summary_of_a_project_saved_before_it_left_the_document_is_still_read(tmp_path):
    """Schema-2 files kept the analysis summary in ``extra["analysis"]``; the cache's copy wins once there."""
    import json

    from vdub_studio.core.project import Project
    from vdub_studio.pipeline import graph

    (tmp_path / "p.vdub").mkdir()
    ref = {"path": "a.mp4", "size": 0, "sha256": ""}
    (tmp_path / "p.vdub" / "project.json").write_text(json.dumps({
        "schema_version": 2, "media": {"target": ref, "dubber": ref}, "consent": [],
        "extra": {"analysis": {"dubber_offset_s": 0.25}}}))
    old = Project.load(tmp_path / "p.vdub", check_media=False)
    assert graph.stored_summary(old) == {"dubber_offset_s": 0.25} and "analysis" not in old.extra
    graph.store_summary(old, {"dubber_offset_s": 0.5})
    assert graph.stored_summary(old) == {"dubber_offset_s": 0.5}


def test_a_face_choice_saved_in_the_old_layout_keeps_its_capture_key(tmp_path):
    """The schema-2 migration must not make the kept tracks unfindable (their file names carry the key)."""
    import json

    from vdub_studio.capture import track as capture_track
    from vdub_studio.core.project import Project
    from vdub_studio.pipeline import stages
    from vdub_studio.pipeline.cache import stage_key

    (tmp_path / "p.vdub").mkdir()
    ref = {"path": "a.mp4", "size": 0, "sha256": "abc"}
    (tmp_path / "p.vdub" / "project.json").write_text(json.dumps({
        "schema_version": 2, "media": {"target": ref, "dubber": ref}, "consent": [],
        "extra": {"target_face": [3, 120.0, 88.5], "dubber_face": 1}}))
    proj = Project.load(tmp_path / "p.vdub", check_media=False)
    for role, saved in (("target", [3, 120.0, 88.5]), ("dubber", 1)):   # the key as schema 2 computed it
        old = stage_key("track_faces", stages.CAPTURE_VERSION, inputs=["abc"],
                        params={"capture_stage": capture_track.STAGE_VERSION, "face": saved})
        assert stages.capture_key(proj, role) == old


def test_the_dubber_frame_is_placed_by_the_requested_document(session):
    """A preview worker shows the dubber where its request's snapshot put it, not where a later edit did."""
    from dataclasses import replace

    before = session.project.snapshot()
    assert session.dubber_index(20) == 20
    session.project.update(params=replace(before.params, dubber_offset_s=0.4))   # 10 frames later
    assert session.dubber_index(20) == 10                                         # the document of now
    assert session.dubber_index(20, doc=before) == 20                             # the request's document
    old = session.source_frame("dubber", 20, doc=before)
    assert abs(int(old.mean()) - (8 * 20 % 256)) <= 3
    assert abs(int(session.source_frame("dubber", 20).mean()) - 8 * 10) <= 3
