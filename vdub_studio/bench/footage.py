"""Real-footage figures of ``bench quality`` and the clips they (and the tests) make from the shared test data.

``occluder_identical``
    A textured occluder (a piece of the flag behind the other HDTF speaker) is
    pasted over the right half of the HDTF talker's mouth in frames 8-22 of her
    first 75 frames; the clip is dubbed with the other speaker's first 75
    frames and rendered losslessly (before encoding): True when every pasted
    pixel comes out exactly as it went in (docs/user_guide.md, "Real footage").
``cut_detected``
    Two GRID clips joined with a hard cut at frame 40: True when the cut is
    found at that frame and ``dub`` refuses the clip (without ``--cuts split``).
"""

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


def occluder_identical(testdata: Path, work: Path, progress=None) -> dict:
    """The ``occluder_identical`` figure (see the module docstring), with the frames it concerns."""
    from vdub_studio.capture import track_clip
    from vdub_studio.core.progress import null_progress
    from vdub_studio.core.project import Project
    from vdub_studio.pipeline.dub import analyse, build_renderer

    progress = progress or null_progress()
    work.mkdir(parents=True, exist_ok=True)
    frames = range(8, 23)
    track = track_clip(testdata / "video" / TALKER, progress=progress.sub(0.0, 0.2, "tracking the talker"))
    masks = with_occluder(work / "occluded.mp4", testdata, track, frames=frames)
    flag = testdata / "video" / FLAG
    with VideoWriter(work / "dubber.mp4", fps=25, width=512, height=512, audio=AudioSource.from_file(flag)) as w:
        for _, rgb in iter_frames(flag, stop=75):
            w.write(rgb)
    proj = Project.create(work / "occluded.vdub", work / "occluded.mp4", work / "dubber.mp4")
    res = analyse(proj, progress=progress.sub(0.2, 0.6, "analysis"))
    renderer = build_renderer(proj, target=res["target_track"], motion=res["motion"],
                              progress=progress.sub(0.6, 0.8, "appearance"))
    identical, changed = True, 0
    try:
        for t, rgb in iter_frames(work / "occluded.mp4"):
            out = renderer.render(t, rgb).frame
            if t in masks:
                m = masks[t]
                identical &= bool(np.array_equal(out[m], rgb[m]))
                changed += int(np.count_nonzero(np.any(out != rgb, axis=2) & ~m) > 0)
            progress.update(0.8 + 0.2 * (t + 1) / 75)
        found = renderer.footage.policy(proj.params).occluded
    finally:
        renderer.close()
    return {"occluder_identical": identical, "occluder_frames": len(frames),
            "occluder_frames_found": int(sum(bool(found[t]) for t in frames)),
            "occluder_false_frames": int(sum(bool(found[t]) for t in range(len(found)) if t not in frames)),
            "occluder_frames_dubbed": changed}


def cut_detected(testdata: Path, work: Path) -> dict:
    """The ``cut_detected`` figure (see the module docstring)."""
    from vdub_studio.core.errors import MediaError
    from vdub_studio.media.cuts import detect_cuts
    from vdub_studio.pipeline.shots import check_cuts

    work.mkdir(parents=True, exist_ok=True)
    a, b = testdata / "video" / "grid_bbaf2n.mpg", testdata / "video" / "grid_pwij3p.mpg"
    clip = work / "cut.mp4"
    with VideoWriter(clip, fps=25, width=360, height=288) as writer:
        for src, start, stop in ((a, 0, 40), (b, 10, 50)):
            for _, rgb in iter_frames(src, start=start, stop=stop):
                writer.write(rgb)
    cuts = [c.frame for c in detect_cuts(clip)]
    try:
        check_cuts(clip, b, policy="refuse")
        refused = False
    except MediaError:
        refused = True
    return {"cut_detected": cuts == [40] and refused, "cuts_found": cuts, "cut_refused": refused}


def two_people(out: Path, testdata: Path, *, speaker: str = "grid_bbaf2n.mpg", other: str = "grid_pwij3p.mpg",
               n: int = 75) -> int:
    """Two GRID speakers side by side: ``other`` on the left (its audio discarded), ``speaker`` on the right,
    shown at 85 % (the smaller face, so that "the largest face" would be the wrong one), with its own audio.

    Returns the x where the right half begins.
    """
    w, h = 360, 288
    small = (int(w * 0.85) // 2 * 2, int(h * 0.85) // 2 * 2)
    left = iter_frames(testdata / "video" / other, stop=n)
    with VideoWriter(out, fps=25, width=2 * w, height=h,
                     audio=AudioSource.from_file(testdata / "video" / speaker)) as writer:
        for (_, a), (_, b) in zip(left, iter_frames(testdata / "video" / speaker, stop=n)):
            right = np.zeros((h, w, 3), np.uint8)
            y0, x0 = (h - small[1]) // 2, (w - small[0]) // 2
            right[y0:y0 + small[1], x0:x0 + small[0]] = cv2.resize(b, small, interpolation=cv2.INTER_AREA)
            writer.write(np.concatenate([a, right], axis=1))
    return w
