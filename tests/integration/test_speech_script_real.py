"""A script on real dub audio is used, or the run says why not (``testdata/video``).

The narrow-band dubs are the GRID clips' own audio transcoded to 8 kHz telephone
quality with PyAV in a temporary folder; the pipeline reads them back at 16 kHz.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import av
import numpy as np
import pytest

from vdub_studio.core.errors import SpeechError
from vdub_studio.media import read_audio
from vdub_studio.speech import align_speech
from vdub_studio.speech.align import MIN_SCRIPT_FIT

from tests.conftest import require

pytestmark = pytest.mark.integration

LABIALS = frozenset({"P", "B", "M"})
GRID = [
    ("grid_pwij3p.mpg", "place white in j three please"),
    ("grid_id2_vcd_swwp2s.mpg", "set white with p two soon"),
    ("grid_bbaf2n.mpg", "bin blue at f two now"),
]


def transcode_audio(src: Path, dst: Path, rate: int) -> Path:
    """The first audio track of ``src`` as a mono 16-bit WAV at ``rate`` Hz."""
    resampler = av.AudioResampler(format="s16", layout="mono", rate=rate)
    with av.open(str(src)) as inp, av.open(str(dst), "w", format="wav") as out:
        stream = out.add_stream("pcm_s16le", rate=rate)
        stream.layout = "mono"
        for frame in inp.decode(audio=0):
            for f in resampler.resample(frame):
                out.mux(stream.encode(f))
        for f in resampler.resample(None):
            out.mux(stream.encode(f))
        out.mux(stream.encode(None))
    return dst


@pytest.mark.parametrize("clip, script", GRID)
def test_8khz_dub_keeps_its_script(testdata, tmp_path, clip, script):
    src = require(testdata / "video" / clip)
    narrow = transcode_audio(src, tmp_path / "dub8k.wav", 8000)
    wide = transcode_audio(src, tmp_path / "dub16k.wav", 16000)
    ref = align_speech(*read_audio(wide), script=script)
    for rate in (16000, None):   # as the pipeline reads it (16 kHz), and at its own 8 kHz
        samples, got_rate = read_audio(narrow, rate=rate)
        al = align_speech(samples, got_rate, script=script)
        assert al.source == "alignment"
        assert [w.label for w in al.words] == [w.label for w in ref.words]
        got = [p for p in al.phones if p.label in LABIALS]
        want = [p for p in ref.phones if p.label in LABIALS]
        assert [p.label for p in got] == [p.label for p in want] and want
        for g, w in zip(got, want):
            assert abs(g.start - w.start) <= 0.07 and abs(g.end - w.end) <= 0.07, (g, w)


def test_8khz_script_aligns_at_every_start(testdata, tmp_path):
    """Where the dub starts in its file (leading silence) does not decide whether its script is used."""
    clip, script = GRID[0]
    samples, rate = read_audio(transcode_audio(require(testdata / "video" / clip), tmp_path / "d.wav", 8000), rate=None)
    for pad in np.arange(0.0, 0.15, 0.025):
        x = np.concatenate([np.zeros(int(pad * rate), np.float32), samples])
        al = align_speech(x, rate, script=script, refine=False)
        assert [w.label for w in al.words] == script.split()


def test_script_of_another_clip_gives_a_warning(testdata):
    """The old aligner placed these words in the audio regardless and the run went on silently."""
    samples, rate = read_audio(require(testdata / "video" / "grid_pwij3p.mpg"))
    wrong = "bin blue at f two now"                       # the script of grid_bbaf2n
    with pytest.raises(SpeechError, match="does not match"):
        align_speech(samples, rate, script=wrong)
    al = align_speech(samples, rate, script=wrong, fallback=True)
    assert al.source == "recognition" and al.words == ()
    assert len(al.warnings) == 1 and "does not match" in al.warnings[0]
    right = align_speech(samples, rate, script=GRID[0][1], fallback=True)
    assert right.source == "alignment" and right.warnings == () and right.fit > MIN_SCRIPT_FIT


def _dub(testdata, tmp_path, script_text):
    target = require(testdata / "video" / "grid_bbaf2n.mpg")
    dubber = require(testdata / "video" / "grid_pwij3p.mpg")
    script = tmp_path / "script.txt"
    script.write_text(script_text)
    out = tmp_path / "out" / "dub.mp4"
    proc = subprocess.run([sys.executable, "-m", "vdub_studio", "dub", str(target), str(dubber), "--script",
                           str(script), "-o", str(out), "--quiet"], capture_output=True, text=True, timeout=600)
    folder = out.parent / "dub.vdub"
    project = json.loads((folder / "project.json").read_text())
    project["analysis"] = json.loads((folder / "cache" / "analysis_summary.json").read_text())
    return proc, project


@pytest.mark.parametrize("text, why", [("bin blue at f two now\n", "does not match"), ("  \n", "no words")])
def test_unusable_script_is_reported_on_the_terminal(testdata, tmp_path, text, why):
    proc, project = _dub(testdata, tmp_path, text)
    assert proc.returncode == 0, proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.startswith("vdub-studio: warning: the script was not used")]
    assert len(lines) == 1 and why in lines[0] and "Traceback" not in proc.stderr
    analysis = project["analysis"]          # kept in the cache, not in the document
    assert analysis["speech_source"] == "recognition"
    assert len(analysis["warnings"]) == 1 and why in analysis["warnings"][0]
    sources = {e["source"] for e in project["events"]}
    assert sources and "alignment" not in sources
