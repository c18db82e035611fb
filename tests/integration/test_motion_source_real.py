"""One project with both a dubber clip and a stem: the editor switches between video- and audio-driven motion."""

from __future__ import annotations

import numpy as np
import pytest

from tests.conftest import require
from vdub_studio.core.commands import SetParamCommand

pytestmark = pytest.mark.integration


def test_switching_the_motion_source_rebuilds_the_motion_and_undoes_exactly(testdata, tmp_path):
    from vdub_studio.bench.audio_driven import write_stem
    from vdub_studio.core.project import MethodParams, Project
    from vdub_studio.pipeline.session import Session

    v = testdata / "video"
    target, dubber = require(v / "grid_bbaf2n.mpg"), require(v / "grid_pwij3p.mpg")
    stem = write_stem(dubber, tmp_path / "stem.wav")
    proj = Project.create(tmp_path / "both.vdub", target, dubber, dub_audio=stem,
                          script="place white in j three please", target_script="bin blue at f two now",
                          params=MethodParams(dubber_offset_s=0.0))
    session = Session(proj)
    try:
        session.analyse()
        video = session.motion
        assert video.driving is None and video.dubber_model is not None
        frame = np.array(session.composite_frame(30), copy=True)
        changed = session.refresh(*session.edit(SetParamCommand("motion_source", "audio")))
        assert (changed.start, changed.stop) == (0, 75)
        audio = session.motion
        assert audio.driving is not None and audio.audio.phones == "aligned"
        assert not np.allclose(audio.final_weights, video.final_weights)
        assert not np.array_equal(session.composite_frame(30), frame)
        assert session.source_frame("dubber", 30).any()            # the dubber clip stays in view to compare
        session.apply(SetParamCommand("motion_source", "video"))
        np.testing.assert_array_equal(session.motion.final_weights, video.final_weights)
        np.testing.assert_array_equal(session.composite_frame(30), frame)
    finally:
        session.close()
