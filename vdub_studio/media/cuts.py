"""Hard cuts inside a clip, found with PySceneDetect's (adaptive) content detector.

A dub is computed for one continuous shot: the face track, the face model, the
appearance and the retrieval's temporal term all assume the picture does not
jump. :func:`detect_cuts` streams the clip on its constant-rate timeline
(:func:`~vdub_studio.media.decode.iter_video_frames`, decoded frames in their
own pixel format), shrinks each frame to about :data:`ANALYSIS_WIDTH` pixels
wide (as PySceneDetect's own scene manager does) while converting it to RGB
(:func:`~vdub_studio.media.analysis.resized`: the full-size frame is never
converted, so the work after decoding does not grow with the frame), and feeds it to :class:`scenedetect.detectors.AdaptiveDetector`. It scores the
change of hue, saturation and luma between consecutive frames (the content
detector's score, 0-255) and reports a cut where the score is both above
:data:`MIN_SCORE` and :data:`ADAPTIVE_RATIO` times the mean score of the frames
around it. A fixed threshold does not fit both kinds of shot: on the shared
clips a cut between two GRID speakers in one studio scores 24 (between two takes
of one speaker 12.6) against at most 2.0 elsewhere, while a talking head at
512x512 scores up to 17 without any cut (and 58 at its cut). A cut is given as the first frame of the new shot.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from vdub_studio.core.progress import Progress, null_progress
from vdub_studio.media.analysis import frame_size, resized

#: Frames are shrunk to about this width before scoring (speed; the score is a mean over pixels).
ANALYSIS_WIDTH = 256
#: A cut's score must be this many times the mean score of its neighbours (PySceneDetect's default).
ADAPTIVE_RATIO = 3.0
#: ... and at least this content score (0-255 scale of mean HSV change). PySceneDetect's default, 15,
#: misses a jump cut between two takes of one GRID speaker in one set (12.6; elsewhere at most 2.0).
MIN_SCORE = 8.0
#: Fewest frames between two cuts (and from the clip's start to the first).
MIN_SHOT_FRAMES = 8


@dataclass(frozen=True)
class Cut:
    """A hard cut: ``frame`` is the first frame after it; ``seconds`` its time on the clip's timeline."""

    frame: int
    seconds: float


def _small(frame) -> np.ndarray:
    """The frame shrunk by a whole factor to about :data:`ANALYSIS_WIDTH` wide, in OpenCV's BGR order
    (PySceneDetect reads that)."""
    w, h = frame_size(frame)
    step = max(int(w // ANALYSIS_WIDTH), 1)
    return np.ascontiguousarray(resized(frame, w // step, h // step)[..., ::-1])


class CutDetector:
    """Finds the hard cuts of a clip from its frames, fed one at a time (see the module docstring).

    :func:`detect_cuts` feeds it a clip it decodes itself; another pass over the
    clip can feed it the frames it decodes anyway (the face capture does,
    ``pipeline/stages.py``), so the clip is not decoded again for its cuts.

    Parameters
    ----------
    fps : float
        The clip's timeline rate.
    n_frames : int
        Frames on the clip's timeline.
    ratio, min_score, min_shot_frames
        As :func:`detect_cuts`.
    """

    def __init__(self, fps: float, n_frames: int, *, ratio: float = ADAPTIVE_RATIO, min_score: float = MIN_SCORE,
                 min_shot_frames: int = MIN_SHOT_FRAMES) -> None:
        from scenedetect.detectors import AdaptiveDetector

        self._fps, self._n = float(fps), int(n_frames)
        self._detector = AdaptiveDetector(adaptive_threshold=float(ratio), min_content_val=float(min_score),
                                          min_scene_len=int(min_shot_frames))
        self._frames: list[int] = []
        self.fed = 0

    def feed(self, t: int, frame) -> None:
        """Timeline frame ``t`` (RGB ``uint8`` or a decoded ``av.VideoFrame``), in increasing order."""
        self._frames.extend(self._detector.process_frame(int(t), _small(frame)))
        self.fed += 1

    def cuts(self) -> list[Cut]:
        """The cuts among the frames fed (call once, after the last)."""
        if hasattr(self._detector, "post_process"):
            self._frames.extend(self._detector.post_process(self._n))
        cuts = sorted({int(f) for f in self._frames if 0 < int(f) < self._n})
        return [Cut(f, f / self._fps) for f in cuts]


def detect_cuts(path: str | os.PathLike, *, ratio: float = ADAPTIVE_RATIO, min_score: float = MIN_SCORE,
                min_shot_frames: int = MIN_SHOT_FRAMES, progress: Progress | None = None) -> list[Cut]:
    """The hard cuts of a clip, in order.

    Parameters
    ----------
    path : path-like
        A video.
    ratio : float
        How many times its neighbours' mean score a cut's score must be.
    min_score : float
        Lowest content score of a cut.
    min_shot_frames : int
        Cuts closer than this to the previous one (or to the start) are not reported.
    progress : Progress, optional
        Updated once per frame.

    Returns
    -------
    list of Cut

    Raises
    ------
    MediaError
        If the file cannot be decoded.
    """
    from vdub_studio.media.decode import iter_video_frames
    from vdub_studio.media.probe import probe

    info = probe(path)
    detector = CutDetector(float(info.fps), info.timeline_frames, ratio=ratio, min_score=min_score,
                           min_shot_frames=min_shot_frames)
    progress = progress or null_progress()
    n = info.timeline_frames
    for t, frame in iter_video_frames(path):
        progress.update(t, n)
        detector.feed(t, frame)
    progress.update(1.0)
    return detector.cuts()
