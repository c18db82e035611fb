"""Text labels of contact sheets and review renders: white letters with an outline that hugs them."""

from __future__ import annotations

import cv2
import numpy as np

from vdub_studio.pipeline.contact import draw_label


def test_outline_sits_around_the_letters_not_beside_them():
    img = np.full((24, 320, 3), 128, np.uint8)
    text = "closed lips 0.28-0.40s (visual, automatic)"
    out = draw_label(img, text)
    bright = out[..., 0] > 140                     # ink (anti-aliased strokes peak near 200)
    dark = out[..., 0] < 60
    assert bright.sum() > 100 and dark.sum() > 100
    # every dark pixel is within two pixels of a bright one (a thicker putText drifts ~14 px right)
    near = cv2.dilate(bright.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    assert not (dark & ~near).any()
    (tw, _), _ = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, 0.4, 1)
    assert not (out[:, 4 + tw + 3:] != 128).any()            # nothing drawn past the text's own width


def test_label_clipped_at_the_image_edge():
    img = np.zeros((10, 30, 3), np.uint8)
    out = draw_label(img, "a long label that does not fit", origin=(4, 8))
    assert out.shape == img.shape and out.max() == 255
