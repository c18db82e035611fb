"""Reel delivery on small made-up reels: PNG-sequence renders, the all-or-nothing hand-off, shot checks."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import cv2
import numpy as np
import pytest

from tests.media.test_conform import H, W, decoded, frames, write
from vdub_studio.core.errors import ProjectError, VdubError
from vdub_studio.media import VideoWriter
from vdub_studio.pipeline.handoff import deliver
from vdub_studio.pipeline.reel_delivery import ShotCut, check_shots, render_reel
from vdub_studio.pipeline.reel_report import write_report
from vdub_studio.pipeline.reel_timeline import reel_timeline, record_ranges


@pytest.fixture
def small(tmp_path):
    pic = write(tmp_path / "pic.mov", frames(12, 0), "prores_hq")   # no timecode
    seq = tmp_path / "renders" / "s2"
    with VideoWriter(seq, fps=25, width=W, height=H, format="png") as w:
        for rgb in frames(4, 5):
            w.write(rgb)
    shots = [ShotCut("s1", 0, 5), ShotCut("s2", 5, 9, seq, status="approved"), ShotCut("s3", 9, 12)]
    return pic, seq, shots


def test_a_png_sequence_render_is_encoded_into_the_reel_and_said_so(small, tmp_path):
    pic, seq, shots = small
    res = render_reel(pic, shots, None, tmp_path / "out.mov")
    assert res.notes == ("frames 5-8 (render of shot s2) were re-encoded to prores_hq: it is a PNG sequence",
                         "no content credentials: no dubbed shot names its shot project, which describes the "
                         "alteration")
    assert res.untouched_copied and res.audio == "none" and res.timecode is None
    got, want = decoded(res.output), decoded(pic)
    assert all(np.array_equal(got[t], want[t]) for t in (0, 4, 9, 11))
    # ProRes 4:2:2 halves the chroma of these per-pixel colour-noise frames: 29.7-29.9 dB is its limit
    pngs = sorted(seq.glob("frame_*.png"))
    assert len(pngs) == 4 and min(cv2.PSNR(got[5 + i], cv2.cvtColor(cv2.imread(str(p)), cv2.COLOR_BGR2RGB))
                                  for i, p in enumerate(pngs)) > 29


def test_the_hand_off_writes_all_three_or_nothing(small, tmp_path):
    pic, seq, shots = small
    out = tmp_path / "hand-off"
    done = deliver(pic, shots, None, out / "reel.mov", otio=out / "reel.otio", report=out / "qc.html")
    assert sorted(p.name for p in out.iterdir()) == ["qc.html", "reel.mov", "reel.otio"]
    assert done.delivery.frames == 12 and done.timeline == out / "reel.otio"
    # a shot project that is not one fails the report, after the reel and the timeline were written
    bad = [*shots[:2], ShotCut("s3", 9, 12, project=tmp_path / "nothing.vdub")]
    with pytest.raises(ProjectError):
        deliver(pic, bad, None, tmp_path / "again" / "reel.mov", otio=tmp_path / "again" / "reel.otio",
                report=tmp_path / "again" / "qc.html")
    assert not (tmp_path / "again").exists()
    with pytest.raises(VdubError, match=r"cannot write --otio .*x.mov: .mov is not a format this command writes; "
                                        r"use .otio, .edl"):
        deliver(pic, shots, None, tmp_path / "x.mov", otio=tmp_path / "x.mov")
    with pytest.raises(VdubError, match=r"cannot write --report .*pic.mov: it is the picture"):
        deliver(pic, shots, None, tmp_path / "y.mov", report=pic)
    assert not (tmp_path / "x.mov").exists() and not (tmp_path / "y.mov").exists()


def test_shots_must_be_a_shot_list_of_the_picture():
    with pytest.raises(VdubError, match=r"shot b \(frames 8-12\) is not inside the picture \(frames 0-9\)"):
        check_shots([ShotCut("a", 0, 8), ShotCut("b", 8, 13)], 10)
    with pytest.raises(VdubError, match="two shots are called a"):
        check_shots([ShotCut("a", 0, 5), ShotCut("a", 5, 10)], 10)
    with pytest.raises(VdubError, match="has the status 'done'"):
        check_shots([ShotCut("a", 0, 5, status="done")], 10)


def test_a_reel_without_timecode_or_stem_starts_at_zero_and_has_no_audio_track(small):
    pic, _, shots = small
    tl = reel_timeline(pic, shots)
    assert [t.name for t in tl.tracks] == ["V1", "V2"]
    assert record_ranges(tl, 1) == [("s2", 5, 9)]
    seq = tl.tracks[1].find_clips()[0].media_reference   # the PNG-sequence render, frame by frame
    assert seq.target_url_for_image_number(3) == (small[1] / "frame_000003.png").resolve().as_uri()


def test_the_report_without_a_picture_is_still_one_valid_page(small, tmp_path):
    _, _, shots = small
    out = write_report(shots, tmp_path / "qc.html")
    root = ET.fromstring(out.read_text().removeprefix("<!DOCTYPE html>"))
    names = [d.get("id") for d in root.iter("div") if d.get("class") == "shot"]
    assert names == ["s1", "s2", "s3"]
    assert [i.get("alt") for i in root.iter("img")] == ["s2: dubbed, frame 7"]


def write_bwf(path, ints: np.ndarray, rate: int, start_of_day_s: float):
    """A 16-bit Broadcast WAV whose first sample sits ``start_of_day_s`` after midnight (bext time_reference)."""
    import av

    with av.open(str(path), "w", format="wav", options={"write_bext": "1"}) as c:
        c.metadata["time_reference"] = str(round(start_of_day_s * rate))
        st = c.add_stream("pcm_s16le", rate=rate)
        st.layout = "stereo"
        f = av.AudioFrame.from_ndarray(ints.reshape(1, -1), format="s16", layout="stereo")
        f.sample_rate, f.pts = rate, 0
        for p in [*st.encode(f), *st.encode(None)]:
            c.mux(p)
    return path


def test_a_stem_placed_by_timecode_is_muxed_unchanged_where_it_belongs(tmp_path):
    import av

    from tests.integration.test_timing_real import decoded_pcm

    pic = write(tmp_path / "pic.mov", frames(25, 0), "prores_hq", timecode="01:00:00:00")
    rate = 48000
    ints = np.random.default_rng(2).integers(-2 ** 15, 2 ** 15, (rate // 2, 2), dtype=np.int16)
    stem = write_bwf(tmp_path / "stem.wav", ints, rate, 3600.25)   # a quarter second after the first frame
    res = render_reel(pic, [ShotCut("a", 0, 25)], stem, tmp_path / "out.mov")
    with av.open(str(res.output)) as c:
        a = c.streams.audio[0]
        assert a.start_time * a.time_base == 0.25
    pcm, _, _ = decoded_pcm(res.output)
    assert np.array_equal(pcm, ints)
    a1 = reel_timeline(pic, [ShotCut("a", 0, 25)], stem).tracks[2]
    gap, clip = list(a1)
    assert gap.duration().value == 12000 and gap.duration().rate == rate   # to the sample, not the frame
    assert clip.source_range.duration.value == rate // 2
