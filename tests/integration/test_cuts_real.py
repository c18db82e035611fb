"""`dub` on a clip with a hard cut: refused, or dubbed as separate shots with the stem untouched."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from tests.conftest import require
from tests.integration.test_timing_real import decoded_pcm, write_pcm
from tests.media.test_cuts import join
from vdub_studio.cli.main import main
from vdub_studio.media import VideoWriter, iter_frames, read_audio

pytestmark = pytest.mark.integration

ACTOR, DUBBER = "grid_bbaf2n.mpg", "grid_pwij3p.mpg"
LAG = 30011


def _faceless(src, out, n=40):
    """The studio wall of a GRID clip (its top-left corner, no face), scaled to the clip's size."""
    with VideoWriter(out, fps=25, width=360, height=288) as writer:
        for _, rgb in iter_frames(src, stop=n):
            writer.write(cv2.resize(np.ascontiguousarray(rgb[:72, :90]), (360, 288), interpolation=cv2.INTER_LINEAR))
    return out


@pytest.fixture(scope="module")
def material(testdata, tmp_path_factory):
    """A target of two shots (the actor, then a shot without a face) and a stem of its length with the take at LAG."""
    d = tmp_path_factory.mktemp("cuts")
    actor, dubber = require(testdata / "video" / ACTOR), require(testdata / "video" / DUBBER)
    wall = _faceless(dubber, d / "wall.mp4")
    target = join(d / "target.mp4", [(actor, 0, 75), (wall, 0, 40)])
    take, rate = read_audio(dubber, rate=None, mono=False)
    n = 115 * rate // 25
    mix = np.zeros((n, take.shape[1]))
    m = min(len(take), n - LAG)
    mix[LAG:LAG + m] += take[:m]
    ints = np.clip(np.round(mix * 32768), -32768, 32767).astype(np.int16)
    write_pcm(d / "stem.wav", ints, rate)
    return target, dubber, d / "stem.wav", ints, rate


def test_a_clip_with_a_cut_is_refused(material, tmp_path, capsys):
    target, dubber, stem, _, _ = material
    capsys.readouterr()
    assert main(["dub", str(target), str(dubber), "--dub-audio", str(stem), "-o", str(tmp_path / "o.mp4"),
                 "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "hard cut at frame 75 (3.00 s)" in err and "--cuts split" in err
    assert list(tmp_path.iterdir()) == []


def test_split_dubs_each_shot_and_keeps_the_stem_and_the_other_frames(material, tmp_path, capsys):
    target, dubber, stem, ints, rate = material
    out = tmp_path / "frames"
    capsys.readouterr()
    assert main(["dub", str(target), str(dubber), "--dub-audio", str(stem), "--cuts", "split", "-o", str(out),
                 "--quiet"]) == 0
    printed = capsys.readouterr().out
    assert "shot_01: frames 0-74 dubbed" in printed and "shot_02: frames 75-114 skipped" in printed
    record = json.loads((tmp_path / "frames.vdub" / "shots.json").read_text())
    assert record["cuts"] == [75] and [s["status"] for s in record["shots"]] == ["dubbed", "skipped"]
    # the stem, bit for bit, over the whole clip
    pcm, out_rate, _ = decoded_pcm(out / "audio.wav")
    assert out_rate == rate and np.array_equal(pcm, ints)
    # the shot without a face is the decoded picture, bit for bit; the dubbed one changed
    pngs = sorted(out.glob("frame_*.png"))
    assert len(pngs) == 115
    frames = dict(iter_frames(target))
    for t in (75, 90, 114):
        assert np.array_equal(cv2.cvtColor(cv2.imread(str(pngs[t])), cv2.COLOR_BGR2RGB), frames[t])
    changed = [t for t in range(75) if not np.array_equal(cv2.cvtColor(cv2.imread(str(pngs[t])), cv2.COLOR_BGR2RGB),
                                                           frames[t])]
    assert len(changed) > 30
    # the take sits where the test put it, on the first shot's timeline
    capsys.readouterr()
    assert main(["info", str(tmp_path / "frames.vdub" / "shot_01.vdub"), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["timing"]["dubber_offset_s"] == pytest.approx(LAG / rate, abs=1e-6)
    assert info["analysis"]["dubber_offset_s"] == pytest.approx(LAG / rate, abs=1e-6)
    assert info["target"]["cuts"] == "none"


def test_info_reports_the_cut(material, tmp_path, capsys):
    from vdub_studio.core.project import Project

    target, dubber, stem, _, _ = material
    Project.create(tmp_path / "p.vdub", target, dubber, dub_audio=stem)
    capsys.readouterr()
    assert main(["info", str(tmp_path / "p.vdub"), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["target"]["cuts"] == [75] and info["dubber"]["cuts"] == "none"


def test_split_with_no_face_in_any_shot_leaves_nothing(testdata, tmp_path, capsys):
    dubber = require(testdata / "video" / DUBBER)
    src = tmp_path / "src"
    src.mkdir()
    wall = _faceless(dubber, src / "wall.mp4")
    other = _faceless(require(testdata / "video" / "sadtalker_WDA_KatieHill_000.mp4"), src / "wall2.mp4")
    target = join(src / "walls.mp4", [(wall, 0, 40), (other, 0, 40)])
    work = tmp_path / "work"
    work.mkdir()
    capsys.readouterr()
    assert main(["dub", str(target), str(dubber), "--cuts", "split", "-o", str(work / "out.mp4"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "no shot of walls.mp4 shows a face" in err
    assert list(work.iterdir()) == []
