"""The reel document: round trip, validation of a damaged reel.json, atomic save."""

from __future__ import annotations

import json
from fractions import Fraction

import pytest

from vdub_studio.core.errors import ProjectError
from vdub_studio.core.project import MediaRef
from vdub_studio.core.reel import REEL_FILE, Reel, Shot, ShotStatus, Take


def _reel(tmp_path) -> Reel:
    pic, stem, take = tmp_path / "pic.mp4", tmp_path / "stem.wav", tmp_path / "take.mp4"
    for p in (pic, stem, take):
        p.write_bytes(p.name.encode())
    folder = tmp_path / "r.vdubreel"
    return Reel(
        folder=folder, picture=MediaRef.of(pic, folder), stem=MediaRef.of(stem, folder), fps=Fraction(25),
        frames=200, start_timecode="01:00:00:00",
        takes=[Take("take", MediaRef.of(take, folder), offset_samples=44100, rate=44100, confidence=0.97)],
        shots=[Shot("shot_01", 0, 75, record_in="01:00:00:00", source_in="01:00:00:00", take="take",
                    face=[10, 120.5, 80.0], face_score=0.61, faces_seen=2),
               Shot("shot_02", 75, 200, status=ShotStatus.SKIPPED, skip_reason="no face in the shot")],
    )


def test_round_trip(tmp_path):
    reel = _reel(tmp_path)
    reel.save()
    back = Reel.load(reel.folder, check_media=True)
    assert back.to_dict() == reel.to_dict()
    assert back.shots[0].face == [10, 120.5, 80.0] and back.shots[1].status is ShotStatus.SKIPPED
    assert back.take("take").start_s() == 1.0 and back.shot_project("shot_01").name == "shot_01.vdub"
    assert back.timecode_of(75) == "01:00:03:00"
    assert [p.name for p in reel.folder.iterdir()] == [REEL_FILE]   # no temporary file left


def test_update_shot_and_status_words(tmp_path):
    reel = _reel(tmp_path)
    s = reel.update_shot("shot_01", status="needs review", notes="check the closures")
    assert s.status is ShotStatus.NEEDS_REVIEW and reel.shot("shot_01").notes == "check the closures"
    with pytest.raises(KeyError, match="shot_01, shot_02"):
        reel.shot("shot_09")


@pytest.mark.parametrize("damage, words", [
    (lambda d: "{not json", "damaged and cannot be read"),
    (lambda d: "[1, 2]", "holds a list, not a reel"),
    (lambda d: json.dumps({**d, "schema_version": 99}), "schema version 99"),
    (lambda d: json.dumps({**d, "schema_version": "1"}), "no integer schema_version"),
    (lambda d: json.dumps({**d, "fps": 25}), "fps must be text"),
    (lambda d: json.dumps({**d, "shots": [{**d["shots"][0], "status": "done"}]}), "status must be one of"),
    (lambda d: json.dumps({**d, "shots": [{**d["shots"][0], "start": 80}]}), "are not a range"),
    (lambda d: json.dumps({**d, "shots": d["shots"] + [{**d["shots"][1], "name": "shot_03"}]}), "overlaps"),
    (lambda d: json.dumps({**d, "shots": [{**d["shots"][0], "take": "other"}]}), "does not hold"),
    (lambda d: json.dumps({**d, "shots": [{**d["shots"][0], "face": "left"}]}), "a face is null"),
    (lambda d: json.dumps({**d, "takes": [{**d["takes"][0], "offset_samples": 1.5}]}), "whole number"),
    (lambda d: json.dumps({k: v for k, v in d.items() if k != "picture"}), "picture must be an object"),
])
def test_a_damaged_reel_json_is_one_sentence(tmp_path, damage, words):
    reel = _reel(tmp_path)
    reel.save()
    file = reel.folder / REEL_FILE
    file.write_text(damage(json.loads(file.read_text())))
    with pytest.raises(ProjectError) as info:
        Reel.load(reel.folder)
    msg = str(info.value)
    assert words in msg and "\n" not in msg and str(file) in msg


def test_not_a_reel_and_changed_media(tmp_path):
    with pytest.raises(ProjectError, match="is not a VDub Studio reel"):
        Reel.load(tmp_path)
    reel = _reel(tmp_path)
    reel.save()
    (tmp_path / "stem.wav").write_bytes(b"changed")
    with pytest.raises(ProjectError, match="dub stem .* has changed"):
        Reel.load(reel.folder, check_media=True)


def test_an_inconsistent_reel_is_not_saved(tmp_path):
    reel = _reel(tmp_path)
    reel.save()
    before = (reel.folder / REEL_FILE).read_text()
    reel.shots.append(Shot("shot_01", 150, 180))
    with pytest.raises(ProjectError, match="share a name"):
        reel.save()
    assert (reel.folder / REEL_FILE).read_text() == before
