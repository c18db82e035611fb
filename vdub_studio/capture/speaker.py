"""Which face speaks: the face whose mouth opens and closes with the original dialogue (docs/reels.md).

A shot of a reel may show several people; the one to dub is the one who
speaks the line. :func:`survey_faces` runs the tracker over the shot once with
room for several faces and keeps, per frame, every face's box and its
inner-lip gap (:func:`~vdub_studio.core.face_geometry.inner_lip_gap`, in the
image plane, divided by the mouth width). :func:`speaking_face` follows each
face through the shot (:func:`~vdub_studio.capture.select.choose_face`) and
correlates its gap with the loudness envelope of the shot's original
dialogue (one value per frame, computed by the caller): a speaker's mouth
opens on the loud syllables, a listener's does not follow them. The face with
the highest Pearson correlation is chosen, and returned as a
``(frame, x, y)`` choice that the capture stage follows.

The score is :func:`~vdub_studio.capture.face_select.speaker_scores` (the one
definition of it, shared with the shot's capture): both curves lose their
moving mean over 0.2 s (the slow part of a loudness curve says only *that*
someone speaks, and everyone who talks in a scene opens the mouth then; what
is left is the syllable rhythm, which only the speaker's mouth follows), and
the mouth may lead the sound by up to 2 frames. Measured on the 20 ordered
pairs of the five shared clips (docs/user_guide.md, "Several faces"): 20
right with :func:`~vdub_studio.capture.face_select.loudness_envelope`, 19 with
``synthesis.stem_acoustics.loudness`` (its 40 dB range clips the peaks); the
earlier 9-frame high-pass without a lag got 12 right.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from vdub_studio.capture.face_select import speaker_scores
from vdub_studio.capture.select import boxes_of, choose_face
from vdub_studio.core.face_geometry import N_VERTICES, inner_lip_gap
from vdub_studio.core.progress import Progress, null_progress



@dataclass(frozen=True)
class FaceSurvey:
    """Every face the tracker saw in a shot.

    Attributes
    ----------
    boxes : list of ndarray, each (k_t, 4)
        Per frame, the faces' boxes ``(x0, y0, x1, y1)`` in pixels.
    gaps : list of ndarray, each (k_t,)
        Per frame, each face's inner-lip gap over its mouth width (positive: open).
    """

    boxes: list[np.ndarray]
    gaps: list[np.ndarray]

    @property
    def faces_seen(self) -> int:
        """Most faces in one frame."""
        return max((len(b) for b in self.boxes), default=0)


@dataclass(frozen=True)
class SpeakerChoice:
    """The face that speaks.

    Attributes
    ----------
    face : tuple (frame, x, y) or None
        A face choice for the capture stage (None: the shot shows one face, or
        no dialogue decides; the capture then takes the largest).
    score : float or None
        Correlation of the chosen face's mouth opening with the dialogue's loudness.
    scores : tuple of float
        The correlation of every candidate, left to right at ``frame`` (NaN: too few frames).
    faces_seen : int
    note : str
        How the choice was made, in words.
    """

    face: tuple[int, float, float] | None
    score: float | None
    scores: tuple[float, ...]
    faces_seen: int
    note: str


def survey_faces(frames: Iterable[tuple[int, np.ndarray]], *, fps: float, width: int, height: int,
                 model_path: str | os.PathLike | None = None, max_faces: int = 4,
                 n_frames: int | None = None, progress: Progress | None = None) -> FaceSurvey:
    """Track every face (up to ``max_faces``) through a shot and keep its box and lip gap.

    Parameters
    ----------
    frames : iterable of (int, ndarray or av.VideoFrame)
        ``(index, frame)`` pairs, indices from 0 and increasing (``media.iter_frames``, or
        ``media.decode.iter_video_frames``: only what the tracker looks at is converted).
    fps : float
        Frame rate (the tracker's timestamps).
    width, height : int
        Frame size.
    model_path : path, optional
        The FaceLandmarker bundle (resolved by default).
    max_faces : int
    n_frames : int, optional
        Length of the shot: the survey is padded with empty frames to it.
    progress : Progress, optional

    Returns
    -------
    FaceSurvey
    """
    from vdub_studio.capture.models import face_landmarker_path
    from vdub_studio.capture.region import RegionTracker

    progress = progress or null_progress()
    boxes: list[np.ndarray] = []
    gaps: list[np.ndarray] = []
    empty_b, empty_g = np.zeros((0, 4)), np.zeros(0)
    # each face on a square around it (capture.region): the work per frame does not grow with the frame
    with RegionTracker(face_landmarker_path(explicit=model_path), max_faces=max_faces) as lm:
        for t, rgb in frames:
            while len(boxes) < t:
                boxes.append(empty_b)
                gaps.append(empty_g)
            det = lm.detect(rgb, int(round(t * 1000.0 / fps)) + 1)
            if det.count:
                pts = det.landmarks[:, :N_VERTICES]
                boxes.append(boxes_of(pts).astype(np.float64))
                gaps.append(np.atleast_1d(inner_lip_gap(pts, up=(0.0, -1.0, 0.0))))
            else:
                boxes.append(empty_b)
                gaps.append(empty_g)
            if n_frames:
                progress.update(min(t + 1, n_frames), n_frames, "looking for the faces")
    while n_frames and len(boxes) < n_frames:
        boxes.append(empty_b)
        gaps.append(empty_g)
    return FaceSurvey(boxes, gaps)


def speaking_face(survey: FaceSurvey, loudness: np.ndarray | None) -> SpeakerChoice:
    """The face whose mouth opening follows the original dialogue's loudness best.

    Parameters
    ----------
    survey : FaceSurvey
    loudness : ndarray, shape (f,), or None
        The original dialogue's loudness per frame of the shot (None: the shot has no original audio).

    Returns
    -------
    SpeakerChoice

    Examples
    --------
    Two faces, the right one opening its mouth on the loud frames:

    >>> rng = np.random.default_rng(1)
    >>> loud = (np.arange(40) % 8 < 4).astype(float)
    >>> boxes = [np.array([[0, 0, 10, 10], [50, 0, 60, 10.]])] * 40
    >>> gaps = [np.array([0.01 * rng.random(), 0.2 * l]) for l in loud]
    >>> c = speaking_face(FaceSurvey(boxes, gaps), loud)
    >>> c.face, round(c.score, 2)
    ((0, 55.0, 5.0), 1.0)
    """
    n = survey.faces_seen
    counts = np.array([len(b) for b in survey.boxes])
    if n == 0:
        return SpeakerChoice(None, None, (), 0, "no face in the shot")
    t0 = int(np.flatnonzero(counts == n)[0])
    centres = (survey.boxes[t0][:, :2] + survey.boxes[t0][:, 2:]) / 2
    order = np.argsort(centres[:, 0], kind="stable")
    loud = None if loudness is None else np.asarray(loudness, dtype=np.float64)
    scores = []
    for j in order:
        choice = (t0, float(centres[j, 0]), float(centres[j, 1]))
        picked = choose_face(survey.boxes, face=choice)
        gap = np.array([survey.gaps[t][k] if k >= 0 else np.nan for t, k in enumerate(picked)])
        if loud is None:
            scores.append(float("nan"))
            continue
        m = min(len(gap), len(loud))
        scores.append(float(speaker_scores([gap[:m]], loud[:m])[0]))
    arr = np.array(scores)
    if loud is None or not np.isfinite(arr).any():
        why = "the shot has no original dialogue" if loud is None else "too few frames show a face"
        return SpeakerChoice(None, None, tuple(scores), n, f"{why}: the largest face is dubbed")
    best = int(np.nanargmax(arr))
    j = order[best]
    face = (t0, round(float(centres[j, 0]), 1), round(float(centres[j, 1]), 1))
    if n == 1:
        return SpeakerChoice(None, float(arr[best]), tuple(scores), 1, "the only face in the shot")
    return SpeakerChoice(face, float(arr[best]), tuple(scores), n,
                         f"face {best} of {n} from the left: its mouth follows the dialogue best")
