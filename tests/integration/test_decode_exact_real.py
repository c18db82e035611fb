"""Decoded frames equal a plain PyAV decode, streamed and by random access (regression:
seeking to 0 in an MPEG program stream landed on the second keyframe)."""

from __future__ import annotations

import av
import numpy as np
import pytest

from tests.conftest import require
from vdub_studio.media import VideoReader, iter_frames

pytestmark = pytest.mark.integration

CLIPS = ["grid_bbaf2n.mpg", "grid_pwij3p.mpg", "grid_id2_vcd_swwp2s.mpg", "sadtalker_WDA_KatieHill_000.mp4"]


@pytest.mark.parametrize("name", CLIPS)
def test_every_frame_matches_plain_decode(testdata, name):
    path = require(testdata / "video" / name)
    with av.open(str(path)) as c:
        plain = [f.to_ndarray(format="rgb24") for f in c.decode(video=0)]
    ours = [rgb for _, rgb in iter_frames(path)]
    assert len(ours) == len(plain)
    for t, (a, b) in enumerate(zip(ours, plain)):
        assert np.array_equal(a, b), f"frame {t} differs"
    order = [len(plain) // 2, 3, 0, len(plain) - 1, 12, 11, 1]
    with VideoReader(path) as reader:
        for t in order:
            assert np.array_equal(reader.frame(t), plain[t]), f"random access to frame {t} differs"
