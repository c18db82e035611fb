"""A reel's shots from an editorial timeline (OpenTimelineIO: .otio, CMX 3600 .edl), and the reel folder's checks."""

from __future__ import annotations

from fractions import Fraction

import opentimelineio as otio
import pytest
from opentimelineio.opentime import RationalTime, TimeRange

from vdub_studio.core.errors import VdubError
from vdub_studio.core.safety import OutputError
from vdub_studio.pipeline.reel import TimelineShot, check_reel_output, read_timeline


def write_timeline(path, shots, *, rate=25, gap_first=0, source_start=90000, global_start=None):
    """An OTIO timeline of one video track: an optional gap, then a clip per ``(start, stop)`` (no gaps between)."""
    tl = otio.schema.Timeline(name="reel")
    if global_start is not None:
        tl.global_start_time = RationalTime(global_start, rate)
    track = otio.schema.Track(kind=otio.schema.TrackKind.Video)
    tl.tracks.append(track)
    if gap_first:
        track.append(otio.schema.Gap(source_range=TimeRange(RationalTime(0, rate), RationalTime(gap_first, rate))))
    for i, (a, b) in enumerate(shots):
        track.append(otio.schema.Clip(
            name=f"src{i}", media_reference=otio.schema.ExternalReference(target_url=f"/media/src{i}.mov"),
            source_range=TimeRange(RationalTime(source_start + 1000 * i, rate), RationalTime(b - a, rate))))
    otio.adapters.write_to_file(tl, str(path))
    return path


@pytest.mark.parametrize("suffix", [".otio", ".edl"])
def test_shots_are_the_clips_of_the_first_video_track(tmp_path, suffix):
    path = write_timeline(tmp_path / f"t{suffix}", [(0, 75), (75, 135), (135, 185)])
    shots = read_timeline(path, fps=Fraction(25), frames=200)
    assert [(s.start, s.stop) for s in shots] == [(0, 75), (75, 135), (135, 185)]
    assert [s.source_in for s in shots] == ["01:00:00:00", "01:00:40:00", "01:01:20:00"]
    assert [s.source_name for s in shots] == ["src0", "src1", "src2"]


def test_a_gap_is_not_a_shot_and_the_global_start_moves_the_record(tmp_path):
    path = write_timeline(tmp_path / "t.otio", [(0, 40), (40, 80)], gap_first=10)
    assert read_timeline(path, fps=Fraction(25), frames=100) == [TimelineShot(10, 50, "01:00:00:00", "src0"),
                                                               TimelineShot(50, 90, "01:00:40:00", "src1")]
    # the timeline starts at 10:00:00:05 and the picture at 10:00:00:00: every clip 5 frames later
    path = write_timeline(tmp_path / "g.otio", [(0, 40)], global_start=900005)
    assert read_timeline(path, fps=Fraction(25), frames=100, start_timecode="10:00:00:00")[0].start == 5


@pytest.mark.parametrize("make, words", [
    (lambda d: write_timeline(d / "t.otio", [(0, 75), (75, 250)]), "outside the picture's 200 frames"),
    (lambda d: (d / "t.otio").write_text("{not json") and d / "t.otio", "cannot read the timeline t.otio"),
    (lambda d: (d / "t.xml").write_text("<xml/>") and d / "t.xml", "read .otio or .edl"),
    (lambda d: d / "missing.edl", "not found"),
])
def test_unusable_timelines_are_one_sentence(tmp_path, make, words):
    with pytest.raises(VdubError) as info:
        read_timeline(make(tmp_path), fps=Fraction(25), frames=200)
    assert words in str(info.value) and "\n" not in str(info.value)


def test_reel_folder_checks(tmp_path):
    holder = tmp_path / "holder.vdubreel"
    holder.mkdir()
    pic = holder / "pic.mp4"
    pic.write_bytes(b"x")
    inputs = [("picture", pic)]
    check_reel_output(tmp_path / "new.vdubreel", inputs, overwrite=False)
    with pytest.raises(OutputError, match="named NAME.vdubreel"):
        check_reel_output(tmp_path / "new", inputs, overwrite=False)
    with pytest.raises(OutputError, match="holds the picture"):
        check_reel_output(holder, inputs, overwrite=True)
    other = tmp_path / "other.vdubreel"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    with pytest.raises(OutputError, match="holds other files"):
        check_reel_output(other, inputs, overwrite=True)
    (other / "reel.json").write_text("{}")
    with pytest.raises(OutputError, match="pass --overwrite"):
        check_reel_output(other, inputs, overwrite=False)
    with pytest.raises(OutputError, match="also holds notes.txt"):
        check_reel_output(other, inputs, overwrite=True)
