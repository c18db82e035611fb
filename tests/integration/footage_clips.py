"""Clips the real-footage tests make from ../shared/testdata: an occluder, two people, a face at the frame edge."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from vdub_studio.core.face_geometry import OUTER_LOWER, OUTER_UPPER
from vdub_studio.media import AudioSource, VideoWriter, iter_frames

TALKER = "sadtalker_WDA_KatieHill_000.mp4"
FLAG = "sadtalker_WDA_AlexandriaOcasioCortez_000.mp4"   # the flag behind her: the occluder's texture


def occluder_patch(testdata: Path, size: tuple[int, int] = (70, 90)) -> tuple[np.ndarray, np.ndarray]:
    """A textured occluder: a rounded piece of the star-spangled flag of another real clip, and its shape."""
    w, h = size
    _, rgb = next(iter_frames(testdata / "video" / FLAG, start=10, stop=11))
    patch = np.ascontiguousarray(rgb[20:20 + h, 10:10 + w])
    shape = np.zeros((h, w), np.uint8)
    cv2.ellipse(shape, (w // 2, h // 2), (w // 2 - 1, h // 2 - 1), 0, 0, 360, 1, -1)
    return patch, shape.astype(bool)


def with_occluder(out: Path, testdata: Path, track, *, frames: range, n: int = 75) -> dict[int, np.ndarray]:
    """The talker's first ``n`` frames, with the occluder over the right half of the mouth in ``frames``.

    The occluder drifts a pixel per frame (a hand is never still). Returns, per
    occluded frame, the mask of the pasted pixels.
    """
    clip = testdata / "video" / TALKER
    patch, shape = occluder_patch(testdata)
    h, w = shape.shape
    masks: dict[int, np.ndarray] = {}
    with VideoWriter(out, fps=25, width=512, height=512, audio=AudioSource.from_file(clip)) as writer:
        for t, rgb in iter_frames(clip, stop=n):
            rgb = np.array(rgb)
            if t in frames:
                lips = track.landmarks[t, list(OUTER_UPPER + OUTER_LOWER), :2]
                cx = int(np.median(lips[:, 0])) + 8 + (t - frames.start)
                cy = int(np.median(lips[:, 1])) - 5
                x0, y0 = cx, cy - h // 2
                rgb[y0:y0 + h, x0:x0 + w][shape] = patch[shape]
                m = np.zeros(rgb.shape[:2], bool)
                m[y0:y0 + h, x0:x0 + w] = shape
                masks[t] = m
            writer.write(rgb)
    return masks
