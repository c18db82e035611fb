"""Which face speaks: the mouth that follows the dialogue's syllables, not only its start and end."""

from __future__ import annotations

import numpy as np

from vdub_studio.capture.speaker import FaceSurvey, speaking_face


def _survey(gaps_left, gaps_right, present_right=None):
    n = len(gaps_left)
    present_right = np.ones(n, bool) if present_right is None else present_right
    boxes, gaps = [], []
    for t in range(n):
        b = [[10, 10, 60, 70]] + ([[200, 12, 250, 72]] if present_right[t] else [])
        g = [gaps_left[t]] + ([gaps_right[t]] if present_right[t] else [])
        boxes.append(np.array(b, float))
        gaps.append(np.array(g, float))
    return FaceSurvey(boxes, gaps)


def test_the_mouth_that_follows_the_syllables_wins_over_one_that_only_talks_at_the_same_time():
    t = np.arange(100)
    talking = (t > 15) & (t < 85)                           # both people talk from 0.6 s to 3.4 s
    syllables = talking * (0.5 + 0.5 * np.sin(2 * np.pi * t / 6.0))
    loud = syllables.astype(float)
    speaker = 0.3 * syllables
    other = 0.3 * talking * (0.5 + 0.5 * np.sin(2 * np.pi * t / 6.0 + 2.5))   # its own rhythm
    c = speaking_face(_survey(other, speaker), loud)
    assert c.face is not None and c.face[1] > 100 and c.faces_seen == 2
    assert c.scores[1] > 0.9 and c.scores[0] < 0.3
    c = speaking_face(_survey(speaker, other), loud)
    assert c.face[1] < 100


def test_gaps_in_a_face_track_and_no_dialogue():
    t = np.arange(60)
    loud = (t % 8 < 4).astype(float)
    present = np.ones(60, bool)
    present[20:30] = False                                    # the right face turns away for 10 frames
    c = speaking_face(_survey(np.zeros(60) + 0.01, 0.2 * loud, present), loud)
    assert c.face[1] > 100 and np.isfinite(c.score)
    none = speaking_face(_survey(np.zeros(60), 0.2 * loud), None)
    assert none.face is None and none.score is None and "no original dialogue" in none.note
    single = speaking_face(FaceSurvey([np.array([[0, 0, 10, 10.]])] * 60, [np.array([0.1 * v]) for v in loud]), loud)
    assert single.face is None and single.faces_seen == 1 and single.score > 0.9
    empty = speaking_face(FaceSurvey([np.zeros((0, 4))] * 5, [np.zeros(0)] * 5), loud[:5])
    assert empty.faces_seen == 0 and empty.note == "no face in the shot"
