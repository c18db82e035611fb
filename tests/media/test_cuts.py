"""Hard cuts inside a clip (PySceneDetect's adaptive content detector) on clips joined from the real ones."""

from __future__ import annotations

import cv2
import pytest

from tests.conftest import require
from vdub_studio.media import VideoWriter, iter_frames, probe
from vdub_studio.media.cuts import detect_cuts

pytestmark = pytest.mark.integration

CLIPS = ("grid_bbaf2n.mpg", "grid_pwij3p.mpg", "grid_id2_vcd_swwp2s.mpg",
         "sadtalker_WDA_KatieHill_000.mp4", "sadtalker_WDA_AlexandriaOcasioCortez_000.mp4")


def join(out, parts, size=(360, 288), fps=25, preset="medium"):
    """Write ``parts`` (``(clip, start, stop)``) one after the other, scaled to ``size``: hard cuts between them."""
    w, h = size
    with VideoWriter(out, fps=fps, width=w, height=h, preset=preset) as writer:
        for clip, start, stop in parts:
            for _, rgb in iter_frames(clip, start=start, stop=stop):
                if rgb.shape[:2] != (h, w):
                    rgb = cv2.resize(rgb, (w, h), interpolation=cv2.INTER_AREA)
                writer.write(rgb)
    return out


@pytest.mark.parametrize("name", CLIPS)
def test_no_cut_in_a_continuous_shot(testdata, name):
    assert detect_cuts(require(testdata / "video" / name)) == []


@pytest.mark.parametrize("second, first_len", [("grid_pwij3p.mpg", 75),             # two speakers, one studio
                                               ("grid_id2_vcd_swwp2s.mpg", 40),     # a jump cut: one speaker
                                               ("sadtalker_WDA_KatieHill_000.mp4", 52)])
def test_a_hard_cut_is_found_to_the_frame(testdata, tmp_path, second, first_len):
    a = require(testdata / "video" / ("grid_pwij3p.mpg" if second != "grid_pwij3p.mpg" else "grid_bbaf2n.mpg"))
    b = require(testdata / "video" / second)
    clip = join(tmp_path / "joined.mp4", [(a, 0, first_len), (b, 10, 70)])
    cuts = detect_cuts(clip)
    assert [c.frame for c in cuts] == [first_len]
    assert cuts[0].seconds == pytest.approx(first_len / float(probe(clip).fps))


def test_a_cut_in_a_1080p_clip_is_found_to_the_frame_on_shrunk_frames(testdata, tmp_path):
    """Frames are shrunk to about ANALYSIS_WIDTH while converting from YUV: the work after decoding is bounded."""
    from vdub_studio.media.analysis import frame_size
    from vdub_studio.media.cuts import ANALYSIS_WIDTH, _small
    from vdub_studio.media.decode import iter_video_frames

    a = require(testdata / "video" / "sadtalker_WDA_KatieHill_000.mp4")
    b = require(testdata / "video" / "sadtalker_WDA_AlexandriaOcasioCortez_000.mp4")
    clip = join(tmp_path / "joined1080.mp4", [(a, 0, 24), (b, 10, 34)], size=(1920, 1080), preset="ultrafast")
    assert [c.frame for c in detect_cuts(clip)] == [24]
    _, frame = next(iter_video_frames(clip))
    small = _small(frame)
    assert frame_size(frame) == (1920, 1080) and ANALYSIS_WIDTH <= small.shape[1] < 2 * ANALYSIS_WIDTH
    assert small.dtype == "uint8" and small.flags.c_contiguous
