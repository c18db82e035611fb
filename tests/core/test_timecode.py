"""SMPTE timecode: labels, drop-frame at 29.97, and what Go to accepts."""

from __future__ import annotations

from fractions import Fraction

import pytest

from vdub_studio.core.timecode import frame_to_timecode, parse_position, timecode_to_frame

NTSC = Fraction(30000, 1001)


def test_non_drop_labels_and_the_last_frame_of_a_3s_shot():
    assert frame_to_timecode(0, 25) == "00:00:00:00"
    assert frame_to_timecode(74, 25) == "00:00:02:24"      # the last frame of 75 is 2.960 s, not 3.000
    assert frame_to_timecode(25 * 3600 + 1, 25) == "01:00:00:01"
    assert timecode_to_frame("01:00:00:01", 25) == 25 * 3600 + 1


def test_drop_frame_skips_labels_not_frames():
    # the label after 00:00:59;29 is 00:01:00;02; each tenth minute keeps ;00 and ;01
    assert frame_to_timecode(1799, NTSC) == "00:00:59;29"
    assert frame_to_timecode(1800, NTSC) == "00:01:00;02"
    assert frame_to_timecode(17982, NTSC) == "00:10:00;00"
    # an hour of 29.97 is 107892 frames: the labels meet the clock
    assert frame_to_timecode(107892, NTSC) == "01:00:00;00"
    for f in list(range(0, 4000, 7)) + [17981, 17982, 17983, 107891]:
        assert timecode_to_frame(frame_to_timecode(f, NTSC), NTSC) == f
    assert frame_to_timecode(1800, NTSC, drop_frame=False) == "00:01:00:00"


def test_parse_position_and_bad_input():
    assert parse_position("00:00:01:05", 25) == 30
    assert parse_position("01:00:01:05", 25, start_frame=25 * 3600) == 30
    assert parse_position("42", 25) == 42
    assert parse_position("2.5s", 25) == 62
    for bad in ("", "abc", "00:00:01:25", "1:2"):
        with pytest.raises(ValueError):
            parse_position(bad, 25)
    with pytest.raises(ValueError):
        frame_to_timecode(-1, 25)
