"""Real-footage policies (pipeline/footage.py): the fade, the head-turn limits and their measured defaults."""

from types import SimpleNamespace

import numpy as np
import pytest

from vdub_studio.core.project import MethodParams
from vdub_studio.core.performance import head_angles
from vdub_studio.pipeline.footage import (MAX_PITCH_DEG, MAX_YAW_DEG, ShotFootage, _turned, footage_policy,
                                          pose_visibility, synthesis_weight)


def test_the_weight_fades_smoothly_out_and_back_in():
    bad = np.zeros(30, bool)
    bad[10:14] = True
    w = synthesis_weight(bad, 4)
    assert (w[10:14] == 0).all() and (w[:5] == 1).all() and (w[19:] == 1).all()
    assert np.all(np.diff(w[5:11]) < 0) and np.all(np.diff(w[13:19]) > 0)   # monotone ramps of 4 frames
    assert np.abs(np.diff(w)).max() < 0.4                                   # no step
    np.testing.assert_allclose(w[6:10], w[14:18][::-1])                    # the same ramp both ways
    assert synthesis_weight(np.zeros(5, bool)).tolist() == [1.0] * 5
    assert synthesis_weight(bad, 0).tolist() == (~bad).astype(float).tolist()


def test_head_angles_follow_known_turns():
    for yaw, pitch in ((30.0, 0.0), (-20.0, 0.0), (0.0, 15.0), (0.0, -10.0)):
        y, p, roll = np.degrees(head_angles(_turned(yaw, pitch)[None])[0])
        assert y == pytest.approx(yaw, abs=1e-6) and p == pytest.approx(pitch, abs=1e-6) and roll == pytest.approx(0)


def test_frames_beyond_the_limits_keep_the_original_with_a_fade():
    yaws = np.concatenate([np.linspace(0, 60, 20), np.linspace(60, 0, 20)])
    rot = np.stack([_turned(a, 0.0) for a in yaws])
    track = SimpleNamespace(rotation=rot)
    pol = footage_policy(track, MethodParams())
    assert pol.turned.tolist() == (yaws > MAX_YAW_DEG).tolist()
    assert (pol.weight[pol.turned] == 0).all() and pol.weight[0] == 1 and pol.weight[-1] == 1
    assert 0 < pol.summary()["faded_frames"] - pol.summary()["turned_frames"] <= 2 * 4
    looser = footage_policy(track, MethodParams(max_yaw_deg=70.0))
    assert not looser.turned.any() and (looser.weight == 1).all()
    shot = ShotFootage(track)
    assert shot.weight_at(20, MethodParams()) == 0.0 and shot.weight_at(20, MethodParams(max_yaw_deg=70.0)) == 1.0
    assert shot.weight_at(99, MethodParams()) == 1.0


def test_the_defaults_are_the_measured_limits_of_the_face_model():
    """measure_pose_limits() gives 42 deg yaw and 25 deg pitch: the defaults pass, one degree more fails."""
    from vdub_studio.pipeline.footage import MIN_FORESHORTENING

    def ok(yaw, pitch):
        seen, fs = pose_visibility(yaw, pitch)
        return seen == 1.0 and fs >= MIN_FORESHORTENING

    assert ok(MAX_YAW_DEG, 0) and ok(-MAX_YAW_DEG, 0) and not ok(MAX_YAW_DEG + 1, 0)
    assert ok(0, MAX_PITCH_DEG) and ok(0, -MAX_PITCH_DEG) and not ok(0, MAX_PITCH_DEG + 1)
    assert MethodParams().max_yaw_deg == MAX_YAW_DEG and MethodParams().max_pitch_deg == MAX_PITCH_DEG


def test_a_face_cut_by_the_frame_edge_is_left_original():
    from vdub_studio.capture import canonical_mesh
    from vdub_studio.pipeline.footage import at_frame_edge

    v = canonical_mesh().vertices
    face = np.zeros((478, 3))
    face[:468, 0] = 200 + 6 * v[:, 0]
    face[:468, 1] = 120 - 6 * v[:, 1]
    shifts = np.arange(0, 150, 5.0)            # the face slides down out of a 400 x 300 frame
    lm = np.stack([face + [0, s, 0] for s in shifts])
    lm[5] = np.nan                              # no face: not at the edge
    edge = at_frame_edge(lm, 400, 300)
    assert not edge[5]
    first = int(np.argmax(edge))
    assert 0 < first and edge[first:].all() and not edge[:first][np.arange(first) != 5].any()
    track = SimpleNamespace(rotation=np.stack([_turned(0, 0)] * len(lm)), landmarks=lm, width=400, height=300)
    pol = footage_policy(track, MethodParams())
    assert (pol.weight[first:] == 0).all() and pol.weight[0] == 1 and pol.summary()["edge_frames"] == len(lm) - first
