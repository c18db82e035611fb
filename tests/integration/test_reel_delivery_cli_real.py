"""``reel render REEL -o OUT --otio T`` and ``reel report REEL -o R`` on a real reel made by ``reel new``.

The reel is the reel branch's material (:func:`vdub_studio.bench.reel.build_material`); one shot is
analysed and rendered in this process (``--workers 0``), then the whole reel is delivered.
"""

from __future__ import annotations

import contextlib
import io
import xml.etree.ElementTree as ET

import numpy as np
import opentimelineio as otio
import pytest

from tests.conftest import require
from tests.integration.test_timing_real import decoded_pcm
from vdub_studio.bench.reel import build_material
from vdub_studio.cli.main import main
from vdub_studio.media import iter_frames, read_audio
from vdub_studio.pipeline.reel_timeline import record_ranges

pytestmark = [pytest.mark.integration, pytest.mark.slow]


def run(args):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(args)
    return code, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def reel(testdata, tmp_path_factory):
    require(testdata / "video" / "grid_bbaf2n.mpg")
    mat = build_material(testdata, tmp_path_factory.mktemp("reel-cli"), dubbed=3)
    folder = mat.picture.parent / "r.vdubreel"
    code, _, err = run(["reel", "new", str(folder), "--picture", str(mat.picture), "--dub-audio", str(mat.stem),
                        "--takes", *[str(t) for t in mat.takes], "--quiet"])
    assert code == 0, err
    return mat, folder


def test_bad_delivery_requests_exit_2_with_one_sentence_before_any_work(reel, tmp_path):
    mat, folder = reel
    for args, said in [
        (["-o", str(mat.picture)], "it is the picture; choose another output"),
        (["-o", str(tmp_path / "r.mov"), "--codec", "mp4"], ".mov is not a format this command writes; use .mp4"),
        (["--otio", str(tmp_path / "r.otio")], "--otio goes with -o"),
    ]:
        code, _, err = run(["reel", "render", str(folder), "--workers", "0", "--quiet", *args])
        assert code == 2 and len(err.strip().splitlines()) == 1 and said in err, err
    err = io.StringIO()
    with contextlib.redirect_stderr(err), pytest.raises(SystemExit) as stop:   # argparse's own exit
        main(["reel", "render", str(folder), "-o", str(tmp_path / "r.mov"), "--codec", "h265"])
    assert stop.value.code == 2 and "invalid choice: 'h265'" in err.getvalue()
    assert list(tmp_path.iterdir()) == [] and not (folder / "renders").exists()


def test_render_delivers_the_reel_and_its_timeline_and_report_shows_every_shot(reel, tmp_path):
    mat, folder = reel
    assert run(["reel", "analyse", str(folder), "--workers", "0", "--shots", "shot_01", "--quiet"])[0] == 0
    out, tl = tmp_path / "reel.mov", tmp_path / "reel.otio"
    code, printed, err = run(["reel", "render", str(folder), "--workers", "0", "--shots", "shot_01", "--format",
                              "prores", "-o", str(out), "--otio", str(tl), "--quiet"])
    assert code == 0, err
    assert f"wrote {out} (" in printed and f"wrote {tl}" in printed
    got = [f for _, f in iter_frames(out)]
    pic = [f for _, f in iter_frames(mat.picture)]
    render = [f for _, f in iter_frames(folder / "renders" / "shot_01.mov")]
    start, stop = mat.shots[0]
    assert len(got) == len(pic) and all(np.array_equal(got[t], render[t - start]) for t in range(start, stop))
    if "frames 75-" in err:   # the picture is not ProRes: its frames were re-encoded, and the run said so
        assert "re-encoded to prores_hq" in err
    # the stem, sample for sample (the picture's stem is PCM)
    stem, rate = read_audio(mat.stem, rate=None, mono=False)
    pcm, out_rate, _ = decoded_pcm(out)
    assert out_rate == rate and pcm.shape == stem.shape
    assert np.array_equal(pcm.astype(np.float64) / 32768.0, stem.astype(np.float64))
    back = otio.adapters.read_from_file(str(tl))
    assert [n for n, _, _ in record_ranges(back, 1)] == ["shot_01"]
    report = tmp_path / "qc.html"
    code, _, err = run(["reel", "report", str(folder), "-o", str(report), "--quiet"])
    assert code == 0, err
    root = ET.fromstring(report.read_text().removeprefix("<!DOCTYPE html>"))
    names = [d.get("id") for d in root.iter("div") if d.get("class") == "shot"]
    assert names == [f"shot_{i:02d}" for i in range(1, len(mat.shots) + 1)]
