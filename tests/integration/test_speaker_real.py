"""Several faces: the speaking one is chosen by its mouth against the shot's own dialogue (docs/user_guide.md)."""

from __future__ import annotations

import itertools
import json

import cv2
import numpy as np
import pytest

from tests.conftest import require
from vdub_studio.capture.face_select import loudness_envelope, speaker_scores
from vdub_studio.core.face_geometry import inner_lip_gap
from vdub_studio.media import iter_frames, probe, read_audio

pytestmark = pytest.mark.integration

CLIPS = ("grid_bbaf2n.mpg", "grid_pwij3p.mpg", "grid_id2_vcd_swwp2s.mpg", "sadtalker_WDA_KatieHill_000.mp4",
         "sadtalker_WDA_AlexandriaOcasioCortez_000.mp4")


def test_every_clips_own_mouth_beats_another_clips_for_its_dialogue(testdata, tracked):
    """All 20 ordered pairs of the five shared clips: the speaker's own mouth scores higher than the other's."""
    opening, envelope = {}, {}
    for name in CLIPS:
        tr = tracked(name)
        opening[name] = inner_lip_gap(np.asarray(tr.raw_landmarks, np.float64), up=(0.0, -1.0, 0.0))
        samples, rate = read_audio(require(testdata / "video" / name), rate=16000)
        envelope[name] = loudness_envelope(samples, rate, fps=tr.fps, n_frames=tr.n_frames)
    margins = []
    for a, b in itertools.permutations(CLIPS, 2):
        n = min(len(opening[a]), len(opening[b]))
        own, other = speaker_scores([opening[a][:n], opening[b][:n]], envelope[a][:n])
        margins.append(own - other)
    assert min(margins) > 0 and np.mean(margins) > 0.15, margins


@pytest.mark.slow
def test_two_people_the_speaker_is_dubbed_and_the_other_face_untouched(testdata, tmp_path, capsys):
    from vdub_studio.bench.footage import two_people
    from vdub_studio.cli.main import main

    require(testdata / "video" / "grid_bbaf2n.mpg")
    clip = tmp_path / "two.mp4"
    half = two_people(clip, testdata)   # the speaker on the right, smaller; the other on the left, silent
    dubber = require(testdata / "video" / "grid_id2_vcd_swwp2s.mpg")
    out = tmp_path / "frames"
    capsys.readouterr()
    assert main(["dub", str(clip), str(dubber), "-o", str(out), "--format", "png", "--quiet",
                 "--no-provenance"]) == 0
    err = capsys.readouterr().err
    assert "following the speaking face, face 1 from the left" in err
    frames = dict(iter_frames(clip))
    pngs = sorted(out.glob("frame_*.png"))
    assert len(pngs) == probe(clip).timeline_frames
    changed = 0
    for t, p in enumerate(pngs):
        got = cv2.cvtColor(cv2.imread(str(p)), cv2.COLOR_BGR2RGB)
        assert np.array_equal(got[:, :half], frames[t][:, :half]), f"frame {t}: the other face changed"
        changed += not np.array_equal(got[:, half:], frames[t][:, half:])
    assert changed > 40   # the speaker is dubbed
    capsys.readouterr()
    assert main(["info", str(tmp_path / "frames.vdub"), "--json"]) == 0
    speaker = json.loads(capsys.readouterr().out)["target"]["speaker"]
    assert speaker["face"] == 1 and speaker["scores"][1] > speaker["scores"][0] + 0.2
