"""The New Project form accepts a dub audio without a dubber video (an audio-driven project)."""

from pathlib import Path

import pytest

from vdub_studio.core.project import Project
from vdub_studio.gui.dialogs import NewProjectDialog

pytestmark = pytest.mark.gui


def test_a_stem_alone_is_enough_and_makes_an_audio_driven_project(qtbot, tmp_path, testdata):
    from tests.conftest import require
    from vdub_studio.bench.audio_driven import write_stem

    target = require(testdata / "video" / "grid_bbaf2n.mpg")
    write_stem(require(testdata / "video" / "grid_pwij3p.mpg"), tmp_path / "stem.wav")
    dlg = NewProjectDialog()
    qtbot.addWidget(dlg)
    dlg.fields["target"].setText(str(target))
    dlg.fields["folder"].setText(str(tmp_path / "new.vdub"))
    dlg.accept()
    assert dlg.result() == 0 and "dub audio alone" in dlg.error.text()   # neither dubber nor stem
    dlg.fields["audio"].setText(str(tmp_path / "stem.wav"))
    dlg.accept()
    assert dlg.result() == 1 and dlg.error.text() == ""
    folder, target, dubber, audio, script = dlg.values()
    assert dubber is None and audio == Path(tmp_path / "stem.wav")
    proj = Project.create(folder, target, dubber, dub_audio=audio, script=script)
    assert Project.load(proj.folder).dubber is None


def test_preflight_says_the_motion_is_audio_driven_and_how_reliable():
    from vdub_studio.pipeline.preflight import preflight_checks

    rows = preflight_checks(target_fps=25.0, audio_driven={"audio_phones": "recognised",
                                                           "audio_reliability": "audio-driven from recognised phones"})
    assert rows[0].name == "motion" and rows[0].level == "warn" and "recognised" in rows[0].value
    assert not any(r.name.startswith("dubber") for r in rows)
    ok = preflight_checks(audio_driven={"audio_phones": "aligned", "audio_reliability": "aligned phones"})
    assert ok[0].level == "ok"
    assert "not analysed" in preflight_checks(audio_driven={})[0].value
    assert preflight_checks(target_fps=25.0)[0].name == "target fps"     # video-driven: unchanged
