"""A script on real dub audio is used, or the run says why not (``testdata/video``).

The narrow-band dubs are the GRID clips' own audio transcoded to 8 kHz telephone
quality with PyAV in a temporary folder; the pipeline reads them back at 16 kHz.
"""

from __future__ import annotations

from pathlib import Path

import av
import numpy as np
import pytest

from vdub_studio.media import read_audio
from vdub_studio.speech import align_speech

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
