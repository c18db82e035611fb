"""`vdub-studio dub TARGET --dub-audio STEM` without a dubber clip, on the real GRID pair."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tests.conftest import require
from vdub_studio.cli.main import main
from vdub_studio.media import probe

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def audio_dub(testdata, tmp_path_factory):
    from vdub_studio.bench.audio_driven import write_stem

    target = require(testdata / "video" / "grid_bbaf2n.mpg")
    dubber = require(testdata / "video" / "grid_pwij3p.mpg")
    work = tmp_path_factory.mktemp("audio-dub")
    stem = write_stem(dubber, work / "stem.wav")          # the dubber's voice without its picture
    (work / "dub.txt").write_text("place white in j three please\n")
    (work / "actor.txt").write_text("bin blue at f two now\n")
    out = work / "dub.mp4"
    assert main(["dub", str(target), "--dub-audio", str(stem), "--script", str(work / "dub.txt"),
                 "--target-script", str(work / "actor.txt"), "-o", str(out), "--quiet"]) == 0
    return target, dubber, stem, out


def test_audio_driven_dub_renders_the_shot_and_says_how_it_was_driven(audio_dub, capsys):
    target, _, _, out = audio_dub
    assert probe(out).n_frames == probe(target).timeline_frames == 75
    capsys.readouterr()
    assert main(["info", str(out.with_suffix(".vdub")), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["dubber"].startswith("none")
    assert info["motion"]["phones"] == "aligned"
    assert "audio-driven" in info["motion"]["source"]
    an = info["analysis"]
    assert an["motion_source"] == "audio" and an["dubber_offset_s"] == 0.0
    assert an["events_by_kind"].get("bilabial", 0) == 2        # /p/ of "place" and "please"
    assert an["max_gap_in_closures"] <= 0.02                    # closed on the mesh, as video-driven
    assert an["audio_fallback_fraction"] < 0.5                  # mostly the actor's own frames


def test_audio_driven_motion_follows_the_hidden_dubbers_mouth_and_is_still_in_silence(audio_dub, tracked):
    from vdub_studio.core.project import Project
    from vdub_studio.media import read_audio
    from vdub_studio.pipeline import stages
    from vdub_studio.pipeline.dub import build_renderer
    from vdub_studio.core.face_geometry import inner_lip_gap, track_lip_gap
    from vdub_studio.pipeline.metrics import correlation, silence_motion, silences

    _, dubber, stem, out = audio_dub
    proj = Project.load(out.with_suffix(".vdub"))
    target_track = stages.capture(proj, "target")
    renderer = build_renderer(proj, target=target_track)
    try:
        motion = renderer.motion
    finally:
        renderer.close()
    synth = inner_lip_gap(motion.synthesised_geometry())
    real = track_lip_gap(tracked(dubber.name))
    assert correlation(synth, real) > correlation(track_lip_gap(target_track), real) + 0.2
    audio, rate = read_audio(stem, rate=16000)
    quiet = silences(audio, rate)
    assert quiet
    assert silence_motion(synth, quiet, 25.0) <= silence_motion(track_lip_gap(target_track), quiet, 25.0)


def test_a_dub_needs_a_dubber_clip_or_a_stem(testdata, tmp_path, capsys):
    target = require(testdata / "video" / "grid_bbaf2n.mpg")
    assert main(["dub", str(target), "-o", str(tmp_path / "x.mp4"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "--dub-audio" in err and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []


def test_contact_sheet_of_an_audio_driven_project_has_a_black_dubber_row(audio_dub, tmp_path):
    import cv2

    _, _, _, out = audio_dub
    png = tmp_path / "sheet.png"
    assert main(["contact-sheet", str(out.with_suffix(".vdub")), "-o", str(png), "--columns", "3", "--cell", "64",
                 "--quiet"]) == 0
    sheet = cv2.imread(str(png))
    block = 20 + 3 * 64                                          # header and three rows per closure
    assert sheet.shape[0] == 2 * block
    dubber_row = sheet[20 + 64 + 16:20 + 128, :]                 # below the cell labels
    assert dubber_row.max() == 0
    assert sheet[20:20 + 64].mean() > 40 and sheet[20 + 128:block].mean() > 40


def test_the_metrics_of_an_audio_driven_project_follow_the_stems_loudness(audio_dub):
    """No dubber video: the opening is judged against the stem's loudness; closures, identity, flicker as ever."""
    from vdub_studio.pipeline.session import Session

    _, _, _, out = audio_dub
    session = Session.open(out.with_suffix(".vdub"))
    try:
        fig = session.metrics()
    finally:
        session.close()
    assert fig["motion_source"] == "audio" and "open_corr" not in fig
    assert fig["open_corr_loudness"] > fig["open_corr_loudness_untouched"] + 0.2   # the dub's voice, not the actor's
    assert fig["closure_hit_rate"] == 1.0 and fig["bilabial_events"] == 2
    assert fig["outside_mask_identical"] is True
    assert fig["silence_motion"] <= fig["silence_motion_untouched"]
    assert 0 < fig["flicker_ratio"] < 1.5
