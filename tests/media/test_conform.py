"""Assembling a picture from runs of files: packets copied where the codec allows, else encoded and said so."""

from __future__ import annotations

import av
import numpy as np
import pytest

from tests.integration.test_timing_real import decoded_pcm, write_pcm
from vdub_studio.core.errors import MediaError
from vdub_studio.media import iter_frames
from vdub_studio.media.conform import CODECS, Run, assemble, codec_spec
from vdub_studio.media.timecode import source_timecode

W, H = 256, 144   # DNxHR's smallest frame is 256x120


def frames(n: int, seed: int) -> list[np.ndarray]:
    """``n`` frames of moving noise over a gradient (something a codec has to work at)."""
    rng = np.random.default_rng(seed)
    base = np.linspace(0, 255, W, dtype=np.float32)[None, :, None] * np.ones((H, 1, 3), np.float32)
    out = []
    for i in range(n):
        noise = rng.normal(0, 20, (H, W, 3))
        out.append(np.clip(np.roll(base, 3 * i, axis=1) + noise + seed * 30, 0, 255).astype(np.uint8))
    return out


def write(path, rgb_frames, codec: str, *, timecode: str | None = None, keyint: int | None = None):
    """Write frames in a delivery codec's own settings (and, for H.264, keyframes every ``keyint``)."""
    spec = CODECS[codec]
    with av.open(str(path), "w", format=spec.muxer) as out:
        if timecode:
            out.metadata["timecode"] = timecode
        s = out.add_stream(spec.encoder, rate=25)
        s.width, s.height, s.pix_fmt = W, H, spec.pix_fmt
        opts = dict(spec.options)
        if keyint:
            opts.update({"g": str(keyint), "sc_threshold": "0", "keyint_min": str(keyint)})
        s.options = opts
        for i, rgb in enumerate(rgb_frames):
            f = av.VideoFrame.from_ndarray(rgb, format="rgb24").reformat(format=spec.pix_fmt)
            f.pts = i
            for p in s.encode(f):
                out.mux(p)
        for p in s.encode():
            out.mux(p)
    return path


def decoded(path) -> list[np.ndarray]:
    return [f for _, f in iter_frames(path)]


@pytest.mark.parametrize("codec", ["prores_hq", "dnxhr_hqx"])
def test_intra_codecs_copy_every_run_bit_for_bit(tmp_path, codec):
    pic = write(tmp_path / "pic.mov", frames(12, 0), codec, timecode="01:00:00:00")
    dub = write(tmp_path / "dub.mov", frames(4, 3), codec)
    rate = 48000
    ints = np.random.default_rng(1).integers(-2 ** 23, 2 ** 23, (rate // 2, 2), dtype=np.int32)
    write_pcm(tmp_path / "stem.wav", ints << 8, rate, codec="pcm_s24le", fmt="s32")
    runs = [Run(0, 5, pic, 0, "picture"), Run(5, 9, dub, 0, "s2"), Run(9, 12, pic, 9, "picture")]
    res = assemble(runs, tmp_path / "out.mov", codec=codec, fps=25, size=(W, H), audio=tmp_path / "stem.wav",
                   timecode="01:00:00:00", reference=pic)
    assert [r.mode for r in res.runs] == ["copy"] * 3 and res.copied_frames == 12
    got, want, d = decoded(res.output), decoded(pic), decoded(dub)
    assert len(got) == 12
    assert all(np.array_equal(got[t], want[t]) for t in (*range(5), *range(9, 12)))
    assert all(np.array_equal(got[t], d[t - 5]) for t in range(5, 9))
    pcm, out_rate, name = decoded_pcm(res.output)
    assert (name, out_rate) == ("pcm_s24le", rate) and np.array_equal(pcm, ints << 8)
    assert res.audio == "copied pcm_s24le"
    assert source_timecode(res.output) == "01:00:00:00"


def test_h264_copies_whole_groups_of_pictures_and_encodes_a_run_that_starts_inside_one(tmp_path):
    pic = write(tmp_path / "pic.mp4", frames(30, 0), "mp4", keyint=10)   # keyframes at 0, 10, 20
    dub = write(tmp_path / "dub.mp4", frames(10, 2), "mp4", keyint=10)
    runs = [Run(0, 10, pic, 0, "picture"), Run(10, 20, dub, 0, "s2"), Run(20, 25, pic, 20, "picture"),
            Run(25, 30, pic, 25, "picture")]
    res = assemble(runs, tmp_path / "out.mp4", codec="mp4", fps=25, size=(W, H), reference=pic)
    modes = [(r.mode, r.reason) for r in res.runs]
    assert [m for m, _ in modes[:2]] == ["copy", "copy"]
    assert modes[3] == ("encode", "frame 25 is not a keyframe")
    # frames 20-24 start a group of pictures: copied only when their packets are a block of their own
    assert modes[2][0] == "copy" or modes[2][1] == "its group of pictures does not end where the run ends"
    got, want, d = decoded(res.output), decoded(pic), decoded(dub)
    assert len(got) == 30
    assert all(np.array_equal(got[t], want[t]) for t in range(10))
    assert all(np.array_equal(got[t], d[t - 10]) for t in range(10, 20))
    if modes[2][0] == "copy":
        assert all(np.array_equal(got[t], want[t]) for t in range(20, 25))
    # the re-encoded frames are close, not equal (and the caller is told which they are)
    err = [np.abs(got[t].astype(int) - want[t].astype(int)).mean() for t in range(25, 30)]
    assert 0 < max(err) < 12


def test_a_picture_in_another_codec_is_encoded_and_says_why(tmp_path):
    pic = write(tmp_path / "pic.mov", frames(6, 0), "prores_hq")
    res = assemble([Run(0, 6, pic, 0, "picture")], tmp_path / "out.mov", codec="dnxhr_hqx", fps=25, size=(W, H))
    assert res.runs[0].mode == "encode" and res.runs[0].reason == "it is prores HQ, not dnxhr_hqx"
    assert len(decoded(res.output)) == 6


def test_bad_requests_are_refused_before_writing(tmp_path):
    pic = write(tmp_path / "pic.mov", frames(4, 0), "prores_hq")
    with pytest.raises(MediaError, match="unknown codec 'h265': use one of mp4, prores_hq, dnxhr_hqx"):
        codec_spec("h265")
    with pytest.raises(MediaError, match="holds 4 frames; picture needs frames 2-5"):
        assemble([Run(0, 4, pic, 2, "picture")], tmp_path / "out.mov", codec="prores_hq", fps=25, size=(W, H))
    with pytest.raises(MediaError, match="must follow each other"):
        assemble([Run(1, 4, pic, 0, "picture")], tmp_path / "out.mov", codec="prores_hq", fps=25, size=(W, H))
    with pytest.raises(MediaError, match="dnxhr_hqx needs frames of at least 256x120; the picture is 96x64"):
        assemble([Run(0, 4, pic, 0, "picture")], tmp_path / "out.mov", codec="dnxhr_hqx", fps=25, size=(96, 64))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pic.mov"]


def test_a_cancelled_delivery_leaves_nothing(tmp_path):
    from vdub_studio.core.errors import Cancelled
    from vdub_studio.core.progress import Progress

    pic = write(tmp_path / "pic.mov", frames(8, 0), "prores_hq")
    progress = Progress(lambda f, m: progress.cancel() if f > 0.4 else None)
    with pytest.raises(Cancelled):
        assemble([Run(0, 8, pic, 0, "picture")], tmp_path / "out" / "reel.mov", codec="mp4", fps=25, size=(W, H),
                 progress=progress)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pic.mov"]


def test_one_file_in_two_runs_is_read_again_from_its_start(tmp_path):
    pic = write(tmp_path / "pic.mov", frames(8, 0), "prores_hq")
    dub = write(tmp_path / "dub.mov", frames(3, 4), "prores_hq")
    runs = [Run(0, 3, dub, 0, "a"), Run(3, 5, pic, 3, "picture"), Run(5, 8, dub, 0, "b")]
    res = assemble(runs, tmp_path / "out.mov", codec="prores_hq", fps=25, size=(W, H))
    got, d, p = decoded(res.output), decoded(dub), decoded(pic)
    assert res.copied_frames == 8
    assert all(np.array_equal(got[t], d[t % 5 if t < 3 else t - 5]) for t in (0, 1, 2, 5, 6, 7))
    assert all(np.array_equal(got[t], p[t]) for t in (3, 4))


def test_a_flac_stem_is_written_as_pcm_of_its_depth_sample_for_sample(tmp_path):
    pic = write(tmp_path / "pic.mov", frames(5, 0), "prores_hq")
    rate = 44100
    ints = np.random.default_rng(3).integers(-2 ** 15, 2 ** 15, (rate // 4, 2), dtype=np.int16)
    with av.open(str(tmp_path / "stem.flac"), "w", format="flac") as c:
        st = c.add_stream("flac", rate=rate)
        st.layout = "stereo"
        f = av.AudioFrame.from_ndarray(ints.reshape(1, -1), format="s16", layout="stereo")
        f.sample_rate, f.pts = rate, 0
        for p in [*st.encode(f), *st.encode(None)]:
            c.mux(p)
    res = assemble([Run(0, 5, pic, 0, "picture")], tmp_path / "out.mov", codec="prores_hq", fps=25, size=(W, H),
                   audio=tmp_path / "stem.flac")
    assert res.audio == "encoded pcm_s16le from flac"
    pcm, out_rate, _ = decoded_pcm(res.output)
    assert out_rate == rate and np.array_equal(pcm, ints)
