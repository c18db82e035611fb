"""Delivering a reel of real shots: the whole picture with dubbed shots in, the stem and the timecode kept,
a timeline that OpenTimelineIO and its CMX 3600 adapter read back, and the QC report.

The reel is made here from ../shared/testdata: three clips joined with hard cuts
(scaled to 360x288) into a ProRes 422 HQ picture starting at 01:00:00:00, and a
24-bit stem. Shot 1 is dubbed for real (``vdub-studio dub`` of its frames, copied
losslessly out of the picture, rendered as ProRes); shot 3's "dub" is its frames
inverted, in H.264, so the delivery has to re-encode it and say so.
"""

from __future__ import annotations

import html.parser
import re
import xml.etree.ElementTree as ET
from dataclasses import replace

import av
import cv2
import numpy as np
import pytest
from av.video.reformatter import ColorRange, Colorspace

from tests.conftest import require
from tests.integration.test_timing_real import decoded_pcm, write_pcm
from vdub_studio.cli.main import main
from vdub_studio.core.errors import VdubError
from vdub_studio.media import VideoWriter, iter_frames, read_audio
from vdub_studio.media.conform import CODECS
from vdub_studio.media.lossless import copy_range_lossless
from vdub_studio.media.timecode import source_timecode
from vdub_studio.pipeline.provenance import read_provenance
from vdub_studio.pipeline.reel_delivery import ShotCut, render_reel
from vdub_studio.pipeline.reel_report import shot_figures, write_report
from vdub_studio.pipeline.reel_timeline import record_ranges, write_edl, write_otio

pytestmark = [pytest.mark.integration, pytest.mark.slow]

SIZE = (360, 288)
PARTS = [("grid_bbaf2n.mpg", 0, 75), ("grid_pwij3p.mpg", 0, 40), ("sadtalker_WDA_KatieHill_000.mp4", 10, 50)]
CUTS = [0, 75, 115, 155]
TC = "01:00:00:00"
TC0 = 90000   # 01:00:00:00 at 25 fps, in frames


def write_picture(path, clips, codec: str, *, keyframes=()):
    """Frames of ``clips`` ((path, start, stop)) scaled to SIZE, in a delivery codec, starting at TC.

    Tagged BT.709 as an editor's export is. For H.264 the first frame of each
    part is forced to be a keyframe, as such an export puts one at each cut.
    """
    spec = CODECS[codec]
    with av.open(str(path), "w", format=spec.muxer) as out:
        out.metadata["timecode"] = TC
        s = out.add_stream(spec.encoder, rate=25)
        s.width, s.height, s.pix_fmt = *SIZE, spec.pix_fmt
        s.options = {**dict(spec.options), **({"forced-idr": "1"} if codec == "mp4" else {})}
        cc = s.codec_context
        cc.colorspace, cc.color_primaries, cc.color_trc, cc.color_range = 1, 1, 1, ColorRange.MPEG
        i = 0
        for clip, a, b in clips:
            for _, rgb in iter_frames(clip, start=a, stop=b):
                if rgb.shape[:2] != SIZE[::-1]:
                    rgb = cv2.resize(rgb, SIZE, interpolation=cv2.INTER_AREA)
                f = av.VideoFrame.from_ndarray(rgb, format="rgb24").reformat(
                    format=spec.pix_fmt, dst_colorspace=Colorspace.ITU709, dst_color_range=ColorRange.MPEG)
                f.pts = i
                if i in keyframes:
                    f.pict_type = av.video.frame.PictureType.I
                i += 1
                for p in s.encode(f):
                    out.mux(p)
        for p in s.encode():
            out.mux(p)
    return path


def frames_of(path) -> list[np.ndarray]:
    return [f for _, f in iter_frames(path)]


@pytest.fixture(scope="module")
def reel(testdata, tmp_path_factory):
    d = tmp_path_factory.mktemp("reel")
    clips = [(require(testdata / "video" / name), a, b) for name, a, b in PARTS]
    picture = write_picture(d / "picture.mov", clips, "prores_hq")
    # the stem: the dubber's take on shot 1, 24-bit stereo, as long as the picture
    take, rate = read_audio(require(testdata / "video" / "grid_pwij3p.mpg"), rate=48000, mono=False)
    n = CUTS[-1] * rate // 25
    mix = np.zeros((n, 2))
    mix[:min(len(take), n)] = take[:n]
    ints = (np.clip(np.round(mix * 2 ** 23), -2 ** 23, 2 ** 23 - 1).astype(np.int32)) << 8
    write_pcm(d / "stem.wav", ints, rate, codec="pcm_s24le", fmt="s32")
    # shot 1 dubbed for real, from its frames of the picture
    shot1 = copy_range_lossless(picture, d / "shot_001.mkv", 0, 75)
    dubbed1 = d / "renders" / "shot_001.mov"
    assert main(["dub", str(shot1), str(require(testdata / "video" / "grid_pwij3p.mpg")), "-o", str(dubbed1),
                 "--format", "prores", "--project", str(d / "shot_001.vdub"), "--no-provenance", "--quiet"]) == 0
    # shot 3's stand-in dub: its frames inverted, in H.264
    dubbed3 = d / "renders" / "shot_003.mp4"
    with VideoWriter(dubbed3, fps=25, width=SIZE[0], height=SIZE[1]) as w:
        for _, rgb in iter_frames(picture, start=115, stop=155):
            w.write(255 - rgb)
    shots = [ShotCut("shot_001", 0, 75, dubbed1, status="approved", project=d / "shot_001.vdub"),
             ShotCut("shot_002", 75, 115, status="skipped", skip_reason="no dub speech in its range"),
             ShotCut("shot_003", 115, 155, dubbed3, status="needs review", notes="stand-in: inverted frames")]
    return {"dir": d, "picture": picture, "stem": d / "stem.wav", "ints": ints, "rate": rate, "shots": shots}


def test_prores_delivery_copies_the_picture_and_the_stem_bit_for_bit(reel, tmp_path):
    out = tmp_path / "delivery" / "reel.mov"
    res = render_reel(reel["picture"], reel["shots"], reel["stem"], out, codec="prores_hq")
    assert res.output == out and res.frames == 155
    got, pic = frames_of(out), frames_of(reel["picture"])
    assert len(got) == 155
    # the untouched shot is the decoded picture, bit for bit; the dubbed shot is its render, bit for bit
    assert all(np.array_equal(got[t], pic[t]) for t in range(75, 115))
    dub1 = frames_of(reel["shots"][0].media)
    assert all(np.array_equal(got[t], dub1[t]) for t in range(75))
    assert sum(not np.array_equal(dub1[t], pic[t]) for t in range(75)) > 30   # the dub did change the mouth
    # shot 3's H.264 render had to be re-encoded: close to it, and the result says so
    dub3 = frames_of(reel["shots"][2].media)
    assert min(cv2.PSNR(got[t], dub3[t - 115]) for t in range(115, 155)) > 35
    assert res.copied_frames == 115 and res.encoded_frames == 40
    assert res.notes == ("frames 115-154 (render of shot shot_003) were re-encoded to prores_hq: it is h264 High, "
                         "not prores_hq", "the content credentials do not cover shot_003 (no shot project)")
    # signed: the re-synthesised frames of shot 1, on the reel's frame numbers (the signature leaves the media alone)
    prov = read_provenance(out)
    assert prov.intact
    edited = [a for x in prov.active["assertions"] if x["label"].startswith("c2pa.actions")
              for a in x["data"]["actions"] if a["action"] == "c2pa.edited"]
    frames = [r["frame"] for ch in edited[0]["changes"] for r in ch["region"] if r["type"] == "frame"]
    assert frames == [{"start": 0, "end": 74}]
    # the stem, sample for sample, and the picture's timecode
    pcm, rate, codec = decoded_pcm(out)
    assert (codec, rate) == ("pcm_s24le", reel["rate"]) and np.array_equal(pcm, reel["ints"])
    assert res.audio == "copied pcm_s24le"
    assert source_timecode(out) == TC and res.timecode == TC
    with av.open(str(out)) as c:
        tracks = [(s.type, s.metadata.get("handler_name"), s.metadata.get("timecode")) for s in c.streams]
    assert ("data", "TimeCodeHandler", TC) in tracks   # the MOV tmcd track


def test_mp4_delivery_of_an_h264_picture_copies_whole_shots(reel, testdata, tmp_path):
    clips = [(require(testdata / "video" / name), a, b) for name, a, b in PARTS]
    picture = write_picture(tmp_path / "picture.mp4", clips, "mp4", keyframes=CUTS[:-1])
    out = tmp_path / "reel.mp4"
    shots = [ShotCut(s.name, s.start, s.stop, s.media) for s in reel["shots"]]
    res = render_reel(picture, shots, reel["stem"], out, codec="mp4")
    got, pic = frames_of(out), frames_of(picture)
    assert len(got) == 155 and all(np.array_equal(got[t], pic[t]) for t in range(75, 115))
    assert res.copied_frames == 80   # the untouched shot and shot 3's render (H.264 with the same settings)
    assert res.notes[0] == "frames 0-74 (render of shot shot_001) were re-encoded to mp4: it is prores HQ, not mp4"
    assert res.notes[1] == "the stem was encoded aac from pcm_s24le (a mp4 file cannot hold it as it is)"
    assert res.notes[2].startswith("no content credentials: no dubbed shot names its shot project")
    assert source_timecode(out) == TC


def test_the_timeline_reads_back_through_otio_and_the_cmx_3600_edl(reel, tmp_path):
    import opentimelineio as otio

    path = write_otio(reel["picture"], reel["shots"], reel["stem"], tmp_path / "reel.otio")
    tl = otio.adapters.read_from_file(str(path))
    assert [t.name for t in tl.tracks] == ["V1", "V2", "A1"]
    assert record_ranges(tl, 0) == [("picture", TC0, TC0 + 155)]
    assert record_ranges(tl, 1) == [("shot_001", TC0, TC0 + 75), ("shot_003", TC0 + 115, TC0 + 155)]
    dub = list(tl.tracks[1].find_clips())
    assert [c.media_reference.target_url for c in dub] == [s.media.resolve().as_uri() for s in reel["shots"][::2]]
    assert [c.metadata["vdub_studio"]["status"] for c in dub] == ["approved", "needs review"]
    stem = list(tl.tracks[2].find_clips())
    assert len(stem) == 1 and stem[0].media_reference.target_url == reel["stem"].resolve().as_uri()
    assert stem[0].source_range.duration.rescaled_to(25).value == 155   # counted in samples
    # the EDL: the reel as delivered, event by event, on the record timecode
    edl = write_edl(reel["picture"], reel["shots"], tmp_path / "reel.edl")
    text = edl.read_text()
    assert "01:00:03:00 01:00:04:15" in text   # shot 3's record in and out
    back = otio.adapters.read_from_file(str(edl), rate=25)
    assert record_ranges(back, 0) == [("shot_001", TC0, TC0 + 75), ("picture", TC0 + 75, TC0 + 115),
                                      ("shot_003", TC0 + 115, TC0 + 155)]


def test_the_report_shows_every_shot_with_its_pictures_figures_and_flags(reel, tmp_path):
    shots = list(reel["shots"])
    shots[0] = replace(shots[0], figures=shot_figures(shots[0].project, quality=True))
    shots[2] = replace(shots[2], figures={"placement_confidence": 0.31, "closure_hit_rate": 0.5, "bilabial_events": 4})
    out = write_report(shots, tmp_path / "report.html", picture=reel["picture"])
    text = out.read_text()
    root = ET.fromstring(text.removeprefix("<!DOCTYPE html>"))   # well-formed
    html.parser.HTMLParser().feed(text)
    blocks = {d.get("id"): d for d in root.iter("div") if d.get("class") == "shot"}
    assert sorted(blocks) == ["shot_001", "shot_002", "shot_003"]
    for name, block in blocks.items():
        imgs = [i.get("src") for i in block.iter("img")]
        assert imgs and all(src.startswith("data:image/") for src in imgs), name
    assert len(list(blocks["shot_001"].iter("img"))) == 3   # picture, dub, closures' contact sheet
    body = ET.tostring(blocks["shot_001"], encoding="unicode")
    assert "closure hit rate" in body and "opening correlation with the dubber" in body and "mouth flicker" in body
    flags = [li.text for li in blocks["shot_003"].iter("li")]
    assert flags == ["low-confidence placement (0.31)", "missed closures: 2 of 4"]
    assert "no dub speech in its range" in ET.tostring(blocks["shot_002"], encoding="unicode")
    assert not re.search(r'src="(?!data:)', text)   # nothing outside the file


def test_bad_requests_are_refused_with_one_sentence_and_nothing_written(reel, tmp_path):
    picture, stem, shots = reel["picture"], reel["stem"], reel["shots"]
    before = sorted(p.name for p in reel["dir"].iterdir())
    cases = [
        (dict(out=picture), "cannot write -o .*picture.mov: it is the picture; choose another output"),
        (dict(out=tmp_path / "r.mov", codec="h265"), "unknown codec 'h265': use one of mp4, prores_hq, dnxhr_hqx"),
        (dict(out=reel["shots"][0].project / "cache" / "r.mov"), "it is part of the project shot_001.vdub"),
        (dict(out=tmp_path / "r.mp4"), r"\.mp4 is not a format this command writes; use \.mov"),
        (dict(out=tmp_path / "r.mov", shots=[ShotCut("a", 0, 80), ShotCut("b", 70, 155)]),
         "shots a and b overlap"),
        (dict(out=tmp_path / "r.mov", shots=[ShotCut("a", 0, 100, reel["shots"][0].media)]),
         "holds 75 frames, the shot 100"),
    ]
    for kw, message in cases:
        args = {"out": None, "codec": "prores_hq", "shots": shots, **kw}
        with pytest.raises(VdubError, match=message) as err:
            render_reel(picture, args["shots"], stem, args["out"], codec=args["codec"])
        assert "\n" not in str(err.value)
    assert list(tmp_path.iterdir()) == [] and sorted(p.name for p in reel["dir"].iterdir()) == before
