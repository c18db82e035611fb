"""Consent records: validation, the project round-trip, the schema step and the undoable command."""

from __future__ import annotations

import json
from fractions import Fraction

import pytest

from vdub_studio.core.commands import CommandStack, Document, SetConsentCommand
from vdub_studio.core.consent import ConsentRecord, consent_warning
from vdub_studio.core.errors import ProjectError
from vdub_studio.core.project import SCHEMA_VERSION, Project
from vdub_studio.core.timebase import Timebase


@pytest.fixture
def project(tmp_path):
    a, b = tmp_path / "actor.mp4", tmp_path / "dubber.mp4"
    a.write_bytes(b"actor")
    b.write_bytes(b"dubber")
    return Project.create(tmp_path / "shot.vdub", a, b)


RECORD = ConsentRecord("Jane Doe (role: Anna)", "CT-2026-0142", "M. Editor", "2026-12-18T07:45:00Z")


def test_consent_records_round_trip_through_project_json(project):
    project.consent = [RECORD, ConsentRecord("Actor 2 (name withheld)", "https://dms.example/ag/77", "QA", "2026-12-01")]
    project.save()
    saved = json.loads((project.folder / "project.json").read_text())
    assert saved["schema_version"] == SCHEMA_VERSION == 3
    assert saved["consent"][0] == {"performer": "Jane Doe (role: Anna)", "agreement": "CT-2026-0142",
                                   "recorded_by": "M. Editor", "recorded_at": "2026-12-18T07:45:00Z"}
    back = Project.load(project.folder)
    assert back.consent == project.consent
    assert all(isinstance(r, ConsentRecord) for r in back.consent)
    assert consent_warning(back.consent) is None


def test_version_1_project_migrates_with_no_consent(project):
    data = json.loads((project.folder / "project.json").read_text())
    data["schema_version"] = 1
    del data["consent"]
    (project.folder / "project.json").write_text(json.dumps(data))
    back = Project.load(project.folder)
    assert back.consent == ()
    assert "no consent record" in consent_warning(back.consent)
    back.save()
    assert json.loads((project.folder / "project.json").read_text())["schema_version"] == 3


@pytest.mark.parametrize("bad", [
    [{"performer": "x", "agreement": "y", "recorded_by": "z"}],                      # no date
    [{"performer": "", "agreement": "y", "recorded_by": "z", "recorded_at": "2026-01-01"}],
    [{"performer": "x", "agreement": "y", "recorded_by": "z", "recorded_at": "yesterday"}],
    [{"performer": 3, "agreement": "y", "recorded_by": "z", "recorded_at": "2026-01-01"}],
    ["x"], {"performer": "x"},
])
def test_damaged_consent_is_a_project_error_naming_the_file(project, bad):
    data = json.loads((project.folder / "project.json").read_text())
    data["consent"] = bad
    (project.folder / "project.json").write_text(json.dumps(data))
    with pytest.raises(ProjectError, match="project.json is damaged"):
        Project.load(project.folder)


def test_record_problems_name_each_field():
    r = ConsentRecord(" ", "y" * 501, "me", "18/12/2026")
    problems = r.problems()
    assert problems[0] == "performer is empty"
    assert "agreement is longer than 500" in problems[1]
    assert "recorded_at must be an ISO 8601" in problems[2]
    assert ConsentRecord(" Jane ", "A", "B", "2026-12-18").validated().performer == "Jane"


def test_set_consent_command_is_one_undo_step(project):
    doc = Document(project, Timebase(Fraction(25), 50))
    stack = CommandStack(doc)
    stack.push(SetConsentCommand((RECORD,)))
    assert project.consent == (RECORD,)
    stack.push(SetConsentCommand(()))
    assert project.consent == ()
    stack.undo()
    assert project.consent == (RECORD,)
    stack.undo()
    assert project.consent == ()
    with pytest.raises(ValueError, match="performer is empty"):
        SetConsentCommand((ConsentRecord("", "a", "b", "2026-12-18"),))
