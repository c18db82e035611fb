import json
from pathlib import Path

import pytest

from vdub_studio.core.errors import ProjectError
from vdub_studio.core.events import EventKind, LipEvent
from vdub_studio.core.project import SCHEMA_VERSION, MethodParams, Project


@pytest.fixture
def media(tmp_path):
    a = tmp_path / "media" / "actor.mp4"
    b = tmp_path / "media" / "dubber.mp4"
    a.parent.mkdir()
    a.write_bytes(b"actor-bytes")
    b.write_bytes(b"dubber-bytes")
    return a, b


def test_create_save_load_round_trip(tmp_path, media):
    a, b = media
    proj = Project.create(tmp_path / "shot.vdub", a, b, script="bin blue")
    proj.events = proj.events + (LipEvent(0.5, 0.6, EventKind.BILABIAL, label="B"),)
    proj.params = MethodParams(w_f=500.0, dubber_offset_s=0.12)
    proj.save()
    data = json.loads((tmp_path / "shot.vdub" / "project.json").read_text())
    assert data["schema_version"] == SCHEMA_VERSION
    assert data["media"]["target"]["path"] == "../media/actor.mp4"
    back = Project.load(tmp_path / "shot.vdub")
    assert back.events == proj.events
    assert back.params.w_f == 500.0 and back.params.dubber_offset_s == 0.12
    assert back.target_path() == a.resolve()
    assert back.dub_audio_path() == b.resolve()
    assert back.name == "shot"


def test_changed_and_missing_media_are_named(tmp_path, media):
    a, b = media
    Project.create(tmp_path / "p.vdub", a, b)
    a.write_bytes(b"edited")
    b.unlink()
    with pytest.raises(ProjectError) as err:
        Project.load(tmp_path / "p.vdub")
    msg = str(err.value)
    assert "actor.mp4 has changed" in msg and "dubber.mp4 is missing" in msg
    proj = Project.load(tmp_path / "p.vdub", check_media=False)
    assert len(proj.media_problems()) == 2


def test_moved_project_folder_with_media_keeps_relative_paths(tmp_path, media):
    a, b = media
    Project.create(tmp_path / "p.vdub", a, b)
    moved = tmp_path.parent / (tmp_path.name + "-moved")
    tmp_path.rename(moved)
    try:
        assert Project.load(moved / "p.vdub").target_path() == (moved / "media" / "actor.mp4").resolve()
    finally:
        moved.rename(tmp_path)


def test_bad_files_give_clear_errors(tmp_path, media):
    with pytest.raises(ProjectError, match="not a VDub Studio project"):
        Project.load(tmp_path)
    (tmp_path / "project.json").write_text("{not json")
    with pytest.raises(ProjectError, match="damaged"):
        Project.load(tmp_path)
    (tmp_path / "project.json").write_text(json.dumps({"schema_version": SCHEMA_VERSION + 1}))
    with pytest.raises(ProjectError, match="schema version"):
        Project.load(tmp_path)
    with pytest.raises(ProjectError, match="not found"):
        Project.create(tmp_path / "x.vdub", tmp_path / "nope.mp4", media[1])


def test_autosave_and_recovery(tmp_path, media):
    proj = Project.create(tmp_path / "p.vdub", *media)
    assert not proj.has_recovery()
    proj.events = [*proj.events, LipEvent(1.0, 1.2)]
    proj.autosave()
    assert proj.has_recovery()
    assert Project.load(proj.folder).events == ()
    assert len(Project.load(proj.folder, recover=True).events) == 1
    proj.save()
    assert not proj.has_recovery()


def test_save_as_rebases_media(tmp_path, media):
    proj = Project.create(tmp_path / "p.vdub", *media)
    (proj.arrays_dir / "x.npy").write_bytes(b"123")
    proj.cache_dir.mkdir(parents=True, exist_ok=True)
    (proj.cache_dir / "fit_face_model-1.npz").write_bytes(b"model")
    other = proj.save_as(tmp_path / "deep" / "q.vdub")
    back = Project.load(other.folder)
    assert back.target_path() == media[0].resolve()
    assert (other.arrays_dir / "x.npy").read_bytes() == b"123"
    assert (other.cache_dir / "fit_face_model-1.npz").read_bytes() == b"model"   # no re-analysis needed
    assert (proj.cache_dir / "fit_face_model-1.npz").is_file()                     # the original keeps its own


def test_unknown_params_ignored():
    p = MethodParams.from_dict({"w_b": 2.0, "future_knob": 3})
    assert p.w_b == 2.0


def test_saved_files_get_the_usual_permissions(tmp_path, media):
    import os
    import stat

    proj = Project.create(tmp_path / "p.vdub", *media)
    mode = stat.S_IMODE(os.stat(proj.folder / "project.json").st_mode)
    assert mode & 0o044 == 0o044  # readable by group and others under the default umask


def test_a_snapshot_is_typed_and_later_edits_do_not_reach_it(tmp_path):
    """What a worker computes from: the document at one moment, immutable, picklable, and what is saved."""
    import dataclasses
    import pickle

    from vdub_studio.core.curves import CurveOverride
    from vdub_studio.core.project import MediaRef

    ref = MediaRef("a.mp4", 0, "")
    p = Project(tmp_path / "p.vdub", ref, ref, events=[LipEvent(1.0, 1.2, id="a")],
                curve_overrides=[{"name": "jawOpen", "keys": [[3, 0.5]], "interpolation": "linear"}],
                gains={"jawOpen": 1.2}, dubber_face=1, teeth_frame=7, suppressed=[[2, 2.5]])
    s = p.snapshot()
    assert (s.events, s.gain_map(), s.dubber_face, s.teeth_frame, s.suppressed) == (
        (LipEvent(1.0, 1.2, id="a"),), {"jawOpen": 1.2}, 1, 7, ((2.0, 2.5),))
    assert s.curve_overrides == (CurveOverride("jawOpen", ((3, 0.5),)),)
    p.events = [*p.events, LipEvent(3.0, 3.2, id="b")]
    p.gains = {"jawOpen": 2.0}
    p.teeth_frame = None
    assert len(s.events) == 1 and s.gain_map() == {"jawOpen": 1.2} and s.teeth_frame == 7
    assert p.snapshot().teeth_frame is None and len(p.snapshot().events) == 2
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.params = None
    with pytest.raises(AttributeError):
        p.events.append(LipEvent(4.0, 4.2))          # the live fields are immutable too: edits replace them
    assert pickle.loads(pickle.dumps(s)) == s
    p.save()
    assert json.loads((p.folder / "project.json").read_text()) == p.snapshot().to_dict()

def _old_layout(tmp_path, media) -> Path:
    """A project folder whose project.json is in the schema-2 layout (the choices in ``extra``)."""
    proj = Project.create(tmp_path / "old.vdub", *media)
    data = json.loads((proj.folder / "project.json").read_text())
    old = {k: data[k] for k in ("media", "script", "params", "events", "curve_overrides", "consent")}
    old.update(schema_version=2, extra={
        "gains": {"jawOpen": 1.4}, "suppressed_events": [[0.6, 0.8]], "target_face": [1, 120.0, 88.5],
        "dubber_face": 0, "teeth_frame": "12",
        "shot": {"clip": "/clips/whole.mov", "frames": [175, 250], "stem_start_s": -7.0, "dubber_start_s": 0.25,
                 "placement_confidence": 0.91},
        "reel_shot": "shot_03",
        "analysis": {"dubber_offset_s": 0.25, "suggested_offset_s": 0.1, "suggestion_confidence": 0.7},
        "target_speaker": {"face": 1, "scores": [0.1, 0.8]}, "reel_analysis": {"fingerprint": "abc"},
        "from_a_newer_version": {"nested": [1, {"x": None}]},
    })
    (proj.folder / "project.json").write_text(json.dumps(old))
    return proj.folder


def test_an_old_layout_is_read_into_typed_fields_and_written_in_the_new_one(tmp_path, media):
    from vdub_studio.core.document import ShotPlacement

    folder = _old_layout(tmp_path, media)
    p = Project.load(folder)
    assert p.gain_map() == {"jawOpen": 1.4} and p.suppressed == ((0.6, 0.8),)
    assert (p.target_face, p.dubber_face, p.teeth_frame, p.reel_shot) == ((1, 120.0, 88.5), 0, 12, "shot_03")
    assert p.shot == ShotPlacement("/clips/whole.mov", (175, 250), -7.0, 0.25, 0.91)
    # computed values are not the document: readable until the cache has its own, never saved again
    assert p.legacy.get("analysis")["suggested_offset_s"] == 0.1 and p.legacy.get("target_speaker")["face"] == 1
    assert dict(p.extra) == {"from_a_newer_version": {"nested": [1, {"x": None}]}}
    p.save()
    data = json.loads((folder / "project.json").read_text())
    assert data["schema_version"] == SCHEMA_VERSION == 3
    assert data["extra"] == {"from_a_newer_version": {"nested": [1, {"x": None}]}}     # kept untouched
    assert data["gains"] == {"jawOpen": 1.4} and data["faces"] == {"target": [1, 120.0, 88.5], "dubber": 0}
    assert data["teeth_frame"] == 12 and data["suppressed_events"] == [[0.6, 0.8]] and data["reel_shot"] == "shot_03"
    assert data["shot"]["frames"] == [175, 250] and "analysis" not in json.dumps(data)
    again = Project.load(folder)
    assert again.snapshot() == p.snapshot()


@pytest.mark.parametrize("patch, words", [
    ({"gains": {"jawOpen": "loud"}}, "gain of jawOpen"),
    ({"faces": {"target": [1]}}, "face choice"),
    ({"teeth_frame": -3}, "teeth_frame"),
    ({"suppressed_events": [[0.1]]}, "suppressed span"),
    ({"shot": {"clip": 3}}, "shot placement"),
    ({"curve_overrides": [{"name": "jawOpen", "keys": [[2, 7.0]]}]}, "outside [0, 1]"),
])
def test_a_damaged_new_layout_is_one_sentence(tmp_path, media, patch, words):
    proj = Project.create(tmp_path / "p.vdub", *media)
    data = {**proj.to_dict(), **patch}
    (proj.folder / "project.json").write_text(json.dumps(data))
    with pytest.raises(ProjectError, match="is damaged") as err:
        Project.load(proj.folder)
    assert words in str(err.value) and "\n" not in str(err.value)


def test_every_field_of_the_snapshot_is_saved_and_read_back():
    """What a worker computes from is exactly what is saved: no field of the document is left out of the file."""
    import dataclasses

    from vdub_studio.core.consent import ConsentRecord
    from vdub_studio.core.curves import CurveOverride
    from vdub_studio.core.document import MediaRef, ProjectSnapshot, ShotPlacement

    ref = MediaRef("a.mp4", 3, "ab")
    full = ProjectSnapshot(ref, MediaRef("b.mp4", 4, "cd")).with_(
        dub_audio=MediaRef("c.wav", 5, "ef"), script="bin blue", target_script="lay red",
        params=MethodParams(w_f=12.0), events=[LipEvent(1.0, 1.2, id="e")],
        curve_overrides=[CurveOverride("jawOpen", ((2, 0.5),), "hold")], gains={"jawOpen": 1.3},
        target_face=(2, 10.0, 20.0), dubber_face=1, teeth_frame=4, suppressed=[(0.5, 0.7)],
        shot=ShotPlacement("/x.mov", (10, 20), stem_start_s=-0.4), reel_shot="shot_02",
        consent=[ConsentRecord("A", "B", "C", "2026-12-18T07:45:00Z")], extra={"later": [1, 2]})
    empty = ProjectSnapshot(MediaRef("other.mp4", 0, ""), None)
    assert all(getattr(full, f.name) != getattr(empty, f.name) for f in dataclasses.fields(ProjectSnapshot))
    assert ProjectSnapshot.from_dict(json.loads(json.dumps(full.to_dict()))) == full
