"""The dub stays where the mix put it: a stem is never moved, the dubber take is placed in it.

Material is built from the real GRID clips in temporary folders: a stem holding
the dubber take's audio at a known sample, under the target's own voice at a
lower level, conformed to the target's length.
"""

from __future__ import annotations

import json

import av
import numpy as np
import pytest

from tests.conftest import require
from vdub_studio.cli.main import main
from vdub_studio.media import read_audio

pytestmark = pytest.mark.integration

ACTOR, DUBBER, STRANGER = "grid_bbaf2n.mpg", "grid_pwij3p.mpg", "grid_id2_vcd_swwp2s.mpg"
LAG = 17677          # stem sample of the take's first frame (0.4008 s at 44.1 kHz)


def write_pcm(path, ints: np.ndarray, rate: int, codec: str = "pcm_s16le", fmt: str = "s16") -> None:
    """Write interleaved integer samples (n, channels) to a WAV file."""
    layout = "mono" if ints.shape[1] == 1 else "stereo"
    with av.open(str(path), "w", format="wav") as c:
        st = c.add_stream(codec, rate=rate)
        st.layout = layout
        frame = av.AudioFrame.from_ndarray(np.ascontiguousarray(ints).reshape(1, -1), format=fmt, layout=layout)
        frame.sample_rate, frame.pts = rate, 0
        for p in st.encode(frame):
            c.mux(p)
        for p in st.encode(None):
            c.mux(p)


def decoded_pcm(path) -> tuple[np.ndarray, int, str]:
    """The integer samples (n, channels) of a file's first audio track, its rate and codec, as decoded."""
    with av.open(str(path)) as c:
        st = c.streams.audio[0]
        parts = []
        for f in c.decode(st):
            a = f.to_ndarray()
            parts.append(a.T if f.format.is_planar else a.reshape(-1, st.channels))
        return np.concatenate(parts), st.rate, st.codec_context.name


@pytest.fixture(scope="module")
def stem(testdata, tmp_path_factory):
    """A stereo 16-bit stem as long as the target: the actor's voice at -12 dB, the take's audio at LAG."""
    target = require(testdata / "video" / ACTOR)
    take, rate = read_audio(require(testdata / "video" / DUBBER), rate=None, mono=False)
    other, _ = read_audio(target, rate=rate, mono=False)
    n = 3 * rate                                   # the target is 75 frames at 25 fps
    mix = np.zeros((n, take.shape[1]))
    mix[:min(len(other), n)] += 0.25 * other[:n]
    m = min(len(take), n - LAG)
    mix[LAG:LAG + m] += take[:m]
    ints = np.clip(np.round(mix * 32768), -32768, 32767).astype(np.int16)
    path = tmp_path_factory.mktemp("stem") / "stem.wav"
    write_pcm(path, ints, rate)
    return path, ints, rate


@pytest.fixture(scope="module")
def stem_dub(testdata, stem, tmp_path_factory):
    path, ints, rate = stem
    out = tmp_path_factory.mktemp("stemdub") / "dub.mov"
    assert main(["dub", str(testdata / "video" / ACTOR), str(testdata / "video" / DUBBER),
                 "--dub-audio", str(path), "-o", str(out), "--quiet"]) == 0
    return out


def test_take_is_placed_to_the_sample(stem, stem_dub, capsys):
    _, _, rate = stem
    capsys.readouterr()
    assert main(["info", str(stem_dub.with_suffix(".vdub")), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    timing = info["timing"]
    assert timing["placement_lag_samples"] == LAG and timing["placement_rate"] == rate
    assert timing["placement_confidence"] > 0.9
    assert timing["dub_start_s"] == 0.0
    # the motion was taken from the dubber at that place
    assert info["analysis"]["dubber_offset_s"] == pytest.approx(LAG / rate, abs=1e-6)
    assert info["analysis"]["offset_measured"] is True
    assert info["analysis"]["target_cuts"] == [] and info["target"]["cuts"] == "none"
    # with a stem nothing is suggested: the stem is not moved
    assert timing["suggested_offset_s"] == "none"


def test_dubber_motion_follows_the_placement(stem, stem_dub):
    """The take starts 0.4008 s into the shot: the actor's first 11 frames keep their own motion."""
    from vdub_studio.core.project import Project
    from vdub_studio.pipeline.dub import build_renderer

    _, _, rate = stem
    proj = Project.load(stem_dub.with_suffix(".vdub"))
    renderer = build_renderer(proj)
    try:
        motion = renderer.motion
    finally:
        renderer.close()
    assert motion.offset_s == pytest.approx(LAG / rate, abs=1e-9) and motion.dub_start_s == 0.0
    covered = np.asarray(motion.transfer.coverage)
    assert np.array_equal(covered, np.arange(75) / 25 >= LAG / rate)


def test_stem_in_the_pcm_output_is_bit_identical(stem, stem_dub):
    _, ints, rate = stem
    out, out_rate, codec = decoded_pcm(stem_dub)
    assert codec == "pcm_s16le" and out_rate == rate
    assert out.shape == ints.shape            # the shot's length: 3 s
    assert np.array_equal(out, ints)


def test_a_range_render_plays_the_stem_from_that_frame(stem, stem_dub, tmp_path):
    from vdub_studio.core.project import Project
    from vdub_studio.pipeline.dub import render_project

    _, ints, rate = stem
    frames = tmp_path / "frames"
    render_project(Project.load(stem_dub.with_suffix(".vdub")), frames, fmt="png", frame_range=(10, 40),
                   passthrough=True)
    out, _, _ = decoded_pcm(frames / "audio.wav")
    a = 10 * rate // 25
    assert np.array_equal(out, ints[a:a + 30 * rate // 25])


def test_24_bit_stem_keeps_its_bits(stem, testdata, tmp_path):
    from vdub_studio.core.project import Project
    from vdub_studio.pipeline.dub import render_project

    _, ints, rate = stem
    deep = (ints.astype(np.int32) << 16) | (np.arange(len(ints), dtype=np.int32)[:, None] % 251 << 8)
    path = tmp_path / "stem24.wav"
    write_pcm(path, deep, rate, codec="pcm_s24le", fmt="s32")
    proj = Project.create(tmp_path / "p.vdub", testdata / "video" / ACTOR, testdata / "video" / DUBBER,
                          dub_audio=path)
    render_project(proj, tmp_path / "o.mov", fmt="prores", passthrough=True)
    out, _, codec = decoded_pcm(tmp_path / "o.mov")
    assert codec == "pcm_s24le" and np.array_equal(out, deep)


def test_take_of_no_shot_is_refused(testdata, stem, tmp_path, capsys):
    path, _, _ = stem
    out = tmp_path / "x.mov"
    capsys.readouterr()
    assert main(["dub", str(testdata / "video" / ACTOR), str(require(testdata / "video" / STRANGER)),
                 "--dub-audio", str(path), "-o", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "does not match the dub stem" in err and "Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_a_take_placed_by_hand_needs_no_match(testdata, stem, tmp_path):
    from dataclasses import replace

    from vdub_studio.core.errors import MediaError
    from vdub_studio.core.project import Project
    from vdub_studio.pipeline.timing import check_take, placement

    path, _, _ = stem
    actor, stranger = testdata / "video" / ACTOR, require(testdata / "video" / STRANGER)
    check_take(actor, stranger, path, match=False)
    proj = Project.create(tmp_path / "p.vdub", actor, stranger, dub_audio=path)
    with pytest.raises(MediaError, match="does not match"):
        placement(proj)
    proj.params = replace(proj.params, dubber_offset_s=0.25)
    p = placement(proj)
    assert (p.dubber_start_s, p.dub_start_s, p.confidence) == (0.25, 0.0, None)


def test_offset_auto_is_refused_with_a_stem_and_at_low_confidence(testdata, stem, tmp_path, capsys):
    path, _, _ = stem
    actor, dubber = str(testdata / "video" / ACTOR), str(testdata / "video" / DUBBER)
    capsys.readouterr()
    assert main(["dub", actor, dubber, "--dub-audio", str(path), "--offset", "auto",
                 "-o", str(tmp_path / "a.mov"), "--quiet"]) == 2
    assert "stem is conformed" in capsys.readouterr().err
    # the GRID pair's voices do not line up: the envelope estimate (about 0.46 s) has a low confidence
    assert main(["dub", actor, dubber, "--offset", "auto", "-o", str(tmp_path / "b.mp4"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "confidence" in err and "below 0.5" in err and len(err.strip().splitlines()) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == []
    assert main(["dub", actor, dubber, "--offset", "soon", "-o", str(tmp_path / "c.mp4"), "--quiet"]) == 2
    assert "--offset takes SECONDS or auto" in capsys.readouterr().err


def test_confident_suggestion_is_applied_only_on_request(testdata, tmp_path):
    """A dubber whose voice is the actor's, 0.3 s late: the suggestion (place the clip 0.3 s earlier)
    is found with a high confidence; nothing moves until it is asked for."""
    from vdub_studio.core.project import Project
    from vdub_studio.media import transcode_passthrough
    from vdub_studio.pipeline.dub import dub_start, dubber_offset
    from vdub_studio.pipeline.timing import apply_offset_request, suggest_offset

    target = testdata / "video" / ACTOR
    audio, rate = read_audio(target, rate=None)
    late = np.concatenate([np.zeros(int(0.3 * rate), np.float32), audio])[:len(audio)]
    dubber = transcode_passthrough(target, tmp_path / "late.mp4", audio=(late, rate))
    proj = Project.create(tmp_path / "p.vdub", target, dubber)
    s = suggest_offset(proj)
    assert s.usable and s.offset_s == pytest.approx(-0.3, abs=0.011)
    assert dubber_offset(proj) == 0.0 and dub_start(proj) == 0.0      # not applied by itself
    assert apply_offset_request(proj, "auto") == s.offset_s
    assert dubber_offset(proj) == dub_start(proj) == s.offset_s        # without a stem the audio moves with it


def _with_timecode(src, dst, timecode: str) -> None:
    """Re-encode a clip's frames (no audio) as MJPEG in a MOV whose tmcd track starts at ``timecode``."""
    from vdub_studio.media import iter_frames, probe

    info = probe(src)
    with av.open(str(dst), "w", format="mov") as c:
        vs = c.add_stream("mjpeg", rate=info.fps)
        vs.width, vs.height, vs.pix_fmt = info.width, info.height, "yuvj420p"
        vs.metadata["timecode"] = timecode
        for t, rgb in iter_frames(src):
            f = av.VideoFrame.from_ndarray(rgb, format="rgb24").reformat(format="yuvj420p")
            f.pts = t
            for p in vs.encode(f):
                c.mux(p)
        for p in vs.encode(None):
            c.mux(p)


def _bwf(path, ints: np.ndarray, rate: int, time_reference: int) -> None:
    with av.open(str(path), "w", format="wav", options={"write_bext": "1"}) as c:
        c.metadata["time_reference"] = str(time_reference)
        st = c.add_stream("pcm_s16le", rate=rate)
        st.layout = "stereo"
        frame = av.AudioFrame.from_ndarray(np.ascontiguousarray(ints).reshape(1, -1), format="s16", layout="stereo")
        frame.sample_rate, frame.pts = rate, 0
        for p in st.encode(frame):
            c.mux(p)
        for p in st.encode(None):
            c.mux(p)


def test_stem_is_placed_by_timecode(testdata, stem, tmp_path):
    """Target at 10:00:00:00, stem starting half a second earlier: the output plays the stem from 0.5 s."""
    from vdub_studio.core.errors import MediaError
    from vdub_studio.core.project import Project
    from vdub_studio.media import transcode_passthrough
    from vdub_studio.pipeline.dub import dub_start, render_project
    from vdub_studio.pipeline.timing import check_take

    _, ints, rate = stem
    target = tmp_path / "target.mov"
    _with_timecode(testdata / "video" / ACTOR, target, "10:00:00:00")
    mute = transcode_passthrough(testdata / "video" / DUBBER, tmp_path / "mute.mp4", audio=False)
    lead = rate // 2
    long = np.concatenate([ints, ints])                     # 6 s of stem from 09:59:59:12
    wav = tmp_path / "stem.wav"
    _bwf(wav, long, rate, 36000 * rate - lead)
    check_take(target, mute, wav)
    proj = Project.create(tmp_path / "p.vdub", target, mute, dub_audio=wav)
    assert dub_start(proj) == pytest.approx(-0.5, abs=1e-9)
    render_project(proj, tmp_path / "o.mov", fmt="prores", passthrough=True)
    out, _, _ = decoded_pcm(tmp_path / "o.mov")
    assert np.array_equal(out, long[lead:lead + 3 * rate])
    far = tmp_path / "far.wav"
    _bwf(far, ints, rate, 37000 * rate)                     # 10:16:40: after the shot
    with pytest.raises(MediaError, match="does not reach the shot"):
        check_take(target, mute, far)


def test_take_at_another_rate_is_placed_to_the_stem_sample(testdata, tmp_path):
    """The take records at 44.1 kHz, the stem is at 48 kHz (resampled by SciPy, not by the project)."""
    from scipy.signal import resample_poly

    from vdub_studio.pipeline.timing import match_take

    take, rate = read_audio(testdata / "video" / DUBBER, rate=None)
    assert rate == 44100
    up = resample_poly(take, 160, 147)
    lag = 48000 + 7
    mix = np.zeros(lag + len(up) + 4800)
    mix[lag:lag + len(up)] = up
    ints = np.clip(np.round(mix * 32768), -32768, 32767).astype(np.int16)[:, None]
    write_pcm(tmp_path / "stem48.wav", ints, 48000)
    m = match_take(testdata / "video" / DUBBER, tmp_path / "stem48.wav")
    assert (m.lag, m.rate) == (lag, 48000) and m.confidence > 0.99


def test_an_offset_set_by_hand_moves_the_take_never_the_stem(testdata, stem, tmp_path, capsys):
    path, ints, rate = stem
    out = tmp_path / "hand.mov"
    assert main(["dub", str(testdata / "video" / ACTOR), str(testdata / "video" / DUBBER), "--dub-audio", str(path),
                 "--offset", "0.5", "-o", str(out), "--quiet"]) == 0
    capsys.readouterr()
    assert main(["info", str(out.with_suffix(".vdub")), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["analysis"]["dubber_offset_s"] == 0.5 and info["analysis"]["dub_start_s"] == 0.0
    assert info["timing"]["offset_source"] == "set by the editor"
    pcm, _, _ = decoded_pcm(out)
    assert np.array_equal(pcm, ints)
