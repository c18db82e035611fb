import numpy as np
import pytest

from vdub_studio.capture.select import boxes_of, choose_face


def box(cx, cy, size):
    return [cx - size / 2, cy - size / 2, cx + size / 2, cy + size / 2]


def crossing(n=40, swap_order=True):
    """Face A moves right, face B left; they cross at frame n/2. The tracker's order flips."""
    frames = []
    for t in range(n):
        a = box(100 + 10 * t, 200, 80)
        b = box(100 + 10 * (n - 1 - t), 210, 80)
        faces = [a, b] if (t < n // 2 or not swap_order) else [b, a]
        frames.append(np.array(faces, float))
    return frames


def test_crossing_faces_keep_identity_not_index():
    frames = crossing()
    chosen = choose_face(frames, face=0)  # leftmost at frame 0: A
    centres = np.array([(frames[t][j, 0] + frames[t][j, 2]) / 2 for t, j in enumerate(chosen)])
    np.testing.assert_allclose(np.diff(centres), 10.0)  # always the face moving right
    assert chosen[0] == 0 and chosen[-1] == 1


def test_index_counts_left_to_right_at_first_frame_with_several():
    frames = [np.array([box(300, 100, 50)])] * 3 + [np.array([box(300, 100, 50), box(100, 100, 50)])] * 3
    # face 0 = the left one, which only appears at frame 3; it is never in frames 0-2
    chosen = choose_face(frames, face=0)
    assert chosen.tolist() == [-1, -1, -1, 1, 1, 1]
    chosen = choose_face(frames, face=1)
    assert chosen.tolist() == [0, 0, 0, 0, 0, 0]
    with pytest.raises(ValueError, match="face index 2"):
        choose_face(frames, face=2)


def test_default_is_largest_and_point_picks_nearest():
    frames = [np.array([box(100, 100, 40), box(300, 100, 90)])] * 4
    assert choose_face(frames).tolist() == [1] * 4
    assert choose_face(frames, face=(110.0, 95.0)).tolist() == [0] * 4
    assert choose_face(frames, face=(2, 290.0, 100.0)).tolist() == [1] * 4
    with pytest.raises(ValueError, match="face must be"):
        choose_face(frames, face=(1.0, 2.0, 3.0, 4.0))


def test_chosen_face_leaving_is_not_replaced_by_another():
    other = box(400, 100, 80)
    frames = [np.array([box(100, 100, 80), other])] * 5 + [np.array([other])] * 5 \
        + [np.array([box(105, 100, 80), other])] * 3
    chosen = choose_face(frames, face=0)
    assert chosen.tolist() == [0] * 5 + [-1] * 5 + [0] * 3


def test_single_face_shot_accepts_every_face_even_after_a_jump():
    frames = [np.array([box(100, 100, 80)])] * 3 + [np.zeros((0, 4))] + [np.array([box(500, 300, 60)])] * 3
    assert choose_face(frames).tolist() == [0, 0, 0, -1, 0, 0, 0]


def test_no_face_anywhere_and_boxes_of():
    assert choose_face([np.zeros((0, 4))] * 3).tolist() == [-1, -1, -1]
    pts = np.array([[[1, 5, 0], [3, 2, 9], [2, 7, -1]]], float)
    np.testing.assert_array_equal(boxes_of(pts), [[1, 2, 3, 7]])
