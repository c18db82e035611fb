"""A project without a dubber clip (audio-driven): created, saved, reopened, refused when it has no dub at all."""

import json

import pytest

from vdub_studio.core.errors import ProjectError
from vdub_studio.core.project import PROJECT_FILE, Project


def _media(tmp_path):
    target = tmp_path / "shot.mp4"
    stem = tmp_path / "stem.wav"
    target.write_bytes(b"video" * 10)
    stem.write_bytes(b"audio" * 10)
    return target, stem


def test_audio_driven_project_round_trips(tmp_path):
    target, stem = _media(tmp_path)
    proj = Project.create(tmp_path / "p.vdub", target, None, dub_audio=stem, script="hello",
                          target_script="what the actor says")
    again = Project.load(tmp_path / "p.vdub")
    assert again.dubber is None and again.dubber_path() is None
    assert again.dub_audio_path() == stem.resolve()
    assert again.target_script == "what the actor says"
    assert again.media_problems() == []
    copy = again.save_as(tmp_path / "copy.vdub")
    assert Project.load(copy.folder).dubber is None and proj.script == "hello"


def test_a_project_needs_a_dubber_or_a_stem(tmp_path):
    target, _ = _media(tmp_path)
    with pytest.raises(ProjectError, match="dubber clip or a dub audio"):
        Project.create(tmp_path / "p.vdub", target, None)
    assert not (tmp_path / "p.vdub").exists()


def test_a_saved_project_without_dubber_and_stem_is_damaged(tmp_path):
    target, stem = _media(tmp_path)
    proj = Project.create(tmp_path / "p.vdub", target, None, dub_audio=stem)
    data = json.loads((proj.folder / PROJECT_FILE).read_text())
    data["media"]["dub_audio"] = None
    (proj.folder / PROJECT_FILE).write_text(json.dumps(data))
    with pytest.raises(ProjectError, match="neither a dubber clip nor a dub audio"):
        Project.load(proj.folder)


def test_older_projects_without_target_script_still_open(tmp_path):
    target, stem = _media(tmp_path)
    dubber = tmp_path / "dubber.mp4"
    dubber.write_bytes(b"dubber" * 10)
    proj = Project.create(tmp_path / "p.vdub", target, dubber)
    data = json.loads((proj.folder / PROJECT_FILE).read_text())
    assert "target_script" not in data          # unchanged layout for video-driven projects
    assert Project.load(proj.folder).target_script is None
