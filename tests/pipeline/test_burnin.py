"""Timecode burn-in: the label sits in the band at the foot of each panel, and its text follows the frame."""

from __future__ import annotations

from fractions import Fraction

import cv2
import numpy as np

from vdub_studio.pipeline.burnin import band_rows, burn_in, caption, caption_scale, start_frame
from vdub_studio.pipeline.dub import review_frame

from tests.clips import write_clip


def _frames(h=360, w=480, seed=0):
    rng = np.random.default_rng(seed)
    return [rng.integers(40, 200, (h, w, 3), dtype=np.uint8) for _ in range(3)]


def test_burn_in_changes_only_the_band_of_each_panel_and_follows_the_frame():
    original, dubber, result = _frames()
    plain = review_frame(original, dubber, result, 300)
    h, w = original.shape[:2]
    panels = [(0, w), (w, 300), (w + 300, w)]
    fps = Fraction(25)
    a = burn_in(plain, caption(100, fps), panels)
    b = burn_in(plain, caption(125, fps), panels)          # one second later
    y0, y1 = band_rows(h)
    (tw, _), _ = cv2.getTextSize(caption(100, fps), cv2.FONT_HERSHEY_SIMPLEX, caption_scale(h), 1)
    assert y1 == h and 0 < y1 - y0 < h // 8
    for out in (a, b):
        assert out.shape == plain.shape
        assert np.array_equal(out[:y0], plain[:y0])       # nothing above the band
        changed = (out != plain).any(axis=2)
        for x, pw in panels:                               # every panel carries the label, near its left edge
            assert changed[y0:, x:x + pw].sum() > 200
            assert not changed[y0:, x + 6 + tw + 4:x + pw].any()   # nothing past the text's own width
        ink = out[y0:] == 255
        assert ink.all(axis=2).sum() > 100                 # white letters ...
        assert (out[y0:][changed[y0:]] < 30).all(axis=1).sum() > 100   # ... with a dark outline
    # two frames a second apart carry different text: their bands differ
    band_a, band_b = a[y0:], b[y0:]
    assert (band_a != band_b).any(axis=2).sum() > 50
    assert np.array_equal(burn_in(plain, caption(100, fps), panels), a)   # the same frame draws the same pixels


def test_plain_frame_gets_one_label_and_the_input_is_untouched():
    frame = _frames(240, 320)[0]
    before = frame.copy()
    out = burn_in(frame, caption(7, 25))
    assert np.array_equal(frame, before)
    y0, _ = band_rows(240)
    assert np.array_equal(out[:y0], frame[:y0]) and (out != frame).any()


def test_caption_counts_from_the_source_timecode_and_drops_frames_at_2997():
    assert caption(30, 25, 90000) == "01:00:01:05  frame 30"
    assert caption(1800, Fraction(30000, 1001)) == "00:01:00;02  frame 1800"
    assert caption(0, 25) == "00:00:00:00  frame 0"


def test_start_frame_reads_the_clips_timecode(tmp_path):
    write_clip(tmp_path / "tc.mov", timecode="01:00:00:00")
    write_clip(tmp_path / "none.mov")
    assert start_frame(tmp_path / "tc.mov") == 90000
    assert start_frame(tmp_path / "none.mov") == 0
