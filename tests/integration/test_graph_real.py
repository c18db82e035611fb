"""The stage graph on a real pair: run(until=) stops where asked, a state is picklable, the motion is computed once."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from tests.conftest import motion_runs, require
from vdub_studio.core.project import Project
from vdub_studio.pipeline import dub, graph

pytestmark = [pytest.mark.integration, pytest.mark.slow]


@pytest.fixture
def project(testdata, tmp_path):
    return Project.create(tmp_path / "grid.vdub", require(testdata / "video" / "grid_bbaf2n.mpg"),
                          require(testdata / "video" / "grid_pwij3p.mpg"), script="place white in j three please")


def test_run_stops_at_the_named_stage_and_goes_on_from_its_state(project, stage_calls):
    state = graph.run(project, until="placement")
    assert state.done == graph.STAGE_NAMES[:4] == ("capture_target", "capture_dubber", "face_models", "placement")
    assert state.target_track is not None and state.target_model is not None and state.dubber_model is not None
    assert state.transfer is None and state.enforcement is None and state.motion is None
    assert [name for name, _ in stage_calls] == list(state.done)

    # a state crosses a process boundary (a child process, a Ray worker) and goes on from there
    state = pickle.loads(pickle.dumps(state))
    del stage_calls[:]
    state = graph.run(project, until="retrieval", state=state)
    assert [name for name, _ in stage_calls] == ["alignment", "transfer", "events", "enforcement", "retrieval"]
    assert state.motion is not None and state.appearance is None
    assert state.detected and list(project.events) == list(state.events)   # detected and applied
    assert state.motion.events == list(state.events)


def test_one_analysis_and_its_render_compute_the_motion_once(project, stage_calls):
    """The command line's sequence (analyse, then the renderer from its results): every stage runs once."""
    res = dub.analyse(project)
    renderer = dub.build_renderer(project, target=res["target_track"], dubber=res["dubber_track"],
                                  motion=res["motion"])
    try:
        frame = renderer.render(30, np.zeros((288, 360, 3), np.uint8)).frame
    finally:
        renderer.close()
    assert frame.shape == (288, 360, 3)
    assert [name for name, _ in stage_calls] == list(graph.STAGE_NAMES)
    assert motion_runs(stage_calls) == [True]
    summary = graph.stored_summary(project)
    assert summary["events_by_kind"] and "analysis" not in project.extra   # kept beside the results
    assert res["summary"] == summary
