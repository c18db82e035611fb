"""The start timecode a clip carries (a QuickTime tmcd track), read through PyAV."""

from __future__ import annotations

import pytest

from tests.clips import write_clip
from vdub_studio.core.errors import MediaError
from vdub_studio.media.timecode import source_timecode


def test_reads_the_start_timecode_or_none(tmp_path):
    write_clip(tmp_path / "tc.mov", "01:00:10:05")
    write_clip(tmp_path / "none.mp4", None, "mp4")
    assert source_timecode(tmp_path / "tc.mov") == "01:00:10:05"
    assert source_timecode(tmp_path / "none.mp4") is None
    (tmp_path / "notes.txt").write_text("no video")
    with pytest.raises(MediaError):
        source_timecode(tmp_path / "notes.txt")
