"""One analysis computes the motion once: the session's renderer takes it instead of recomputing it."""

from __future__ import annotations

import numpy as np
import pytest

from tests.conftest import motion_runs, require
from vdub_studio.core.commands import ReplaceEventsCommand, SetParamCommand, suppressed_spans
from vdub_studio.core.project import Project
from vdub_studio.pipeline.motion import merge_with_edits
from vdub_studio.pipeline.session import Session

pytestmark = [pytest.mark.integration, pytest.mark.slow]


@pytest.fixture
def folder(testdata, tmp_path):
    folder = tmp_path / "grid.vdub"
    Project.create(folder, require(testdata / "video" / "grid_bbaf2n.mpg"),
                   require(testdata / "video" / "grid_pwij3p.mpg"), script="place white in j three please")
    return folder


def _apply_detections(session, detected):
    """What the editor does when the analysis job ends (one undoable command)."""
    current = list(session.project.events)
    merged = merge_with_edits(current, list(detected), suppressed_spans(session.project))
    if set(merged) != set(current):
        session.apply(ReplaceEventsCommand(merged))


def test_scripted_analysis_then_preview_and_export(folder, stage_calls, tmp_path):
    s = Session.open(folder)
    try:
        s.analyse(apply_events=True)
        assert motion_runs(stage_calls) == [True]
        s.composite_frame(30)
        s.export(tmp_path / "curves.csv", "curves_csv")
        assert motion_runs(stage_calls) == [True]               # the renderer took the analysis's motion
    finally:
        s.close()


def test_editor_analysis_applies_its_detections_without_a_second_motion(folder, stage_calls):
    s = Session.open(folder)
    try:
        detected = s.analyse(apply_events=False)
        assert detected and s.project.events == ()  # the editor applies them itself
        _apply_detections(s, detected)
        frame = s.composite_frame(40)
        assert motion_runs(stage_calls) == [True]
        got = s.renderer().motion
    finally:
        s.close()
    # the shared motion is the one a fresh session computes from the same (unsaved) project
    s = Session(s.project)
    try:
        fresh = s.renderer().motion
        assert motion_runs(stage_calls) == [True, False]
        np.testing.assert_array_equal(fresh.enforcement.beta, got.enforcement.beta)
        np.testing.assert_array_equal(fresh.retrieval.indices, got.retrieval.indices)
        np.testing.assert_array_equal(s.composite_frame(40), frame)
    finally:
        s.close()


def test_an_edit_after_the_analysis_is_not_lost(folder, stage_calls):
    s = Session.open(folder)
    try:
        detected = s.analyse(apply_events=False)
        s.edit(SetParamCommand("expressiveness", 0.5))   # before any renderer exists
        _apply_detections(s, detected)
        s.composite_frame(10)
        assert motion_runs(stage_calls) == [True, False]        # the motion is recomputed for the new parameter
        assert s.renderer().motion.transfer is not None
    finally:
        s.close()
