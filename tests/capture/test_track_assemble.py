"""The capture stage after the tracker, on synthetic detections of a known posed mesh."""

import numpy as np
import pytest
from tests.capture.capture_synth import FLIP, pose_face, rotation

from vdub_studio.capture.landmarker import Detections
from vdub_studio.capture.temporal import TemporalFilter
from vdub_studio.capture.track import assemble_track, track_faces
from vdub_studio.core.errors import NoFaceError

W, H, FPS = 1280, 720, 25.0


def poses(n):
    t = np.arange(n)
    rots = [rotation(0.2 * np.sin(k / 9), 0.1 * np.cos(k / 7), 0.05 * np.sin(k / 5)) for k in t]
    scales = 12.0 + 0.5 * np.sin(t / 11)
    trans = np.stack([320 + 20 * np.sin(t / 13), 240 + 10 * np.cos(t / 8), 0 * t], axis=1)
    return rots, scales, trans


def detections(mesh, n, *, missing=(), glitch=(), blend_fn=None):
    rots, scales, trans = poses(n)
    idx, dets = [], []
    for k in range(n):
        idx.append(k)
        if k in missing:
            dets.append(Detections(np.zeros((0, 478, 3), np.float32), np.zeros((0, 52), np.float32),
                                   np.zeros((0, 4, 4), np.float32)))
            continue
        lm = pose_face(mesh, rots[k], scales[k], trans[k])
        if k in glitch:
            lm = lm + np.float32(60.0)  # the whole face jumps 5 cm for one frame
        bs = np.full((1, 52), 0.1 if blend_fn is None else blend_fn(k), np.float32)
        m = np.eye(4, dtype=np.float32)
        m[:3, :3] = rots[k]
        m[:3, 3] = [0, 0, -40 - k * 0.1]
        dets.append(Detections(lm[None], bs, m[None]))
    return idx, dets


def assemble(mesh, idx, dets, **kw):
    kw.setdefault("filter", None)
    return assemble_track(idx, dets, n_frames=len(idx), fps=FPS, width=W, height=H, mesh=mesh, **kw)


def test_pose_and_canonical_are_recovered(synthetic_mesh):
    n = 30
    track = assemble(synthetic_mesh, *detections(synthetic_mesh, n))
    rots, scales, trans = poses(n)
    assert track.valid.all() and not track.interpolated.any() and track.n_frames == n
    np.testing.assert_allclose(track.canonical, np.broadcast_to(synthetic_mesh.vertices, (n, 468, 3)), atol=2e-3)
    np.testing.assert_allclose(track.rotation, np.stack([r @ FLIP for r in rots]), atol=1e-4)
    np.testing.assert_allclose(track.scale, scales, rtol=1e-4)
    np.testing.assert_allclose(track.translation, trans, atol=0.02)
    # the contract of FaceTrack: landmarks ~= scale * canonical @ R.T + t
    back = track.scale[:, None, None] * np.einsum("fni,fji->fnj", track.canonical, track.rotation) \
        + track.translation[:, None]
    np.testing.assert_allclose(back, track.landmarks[:, :468], atol=0.05)
    assert track.confidence.min() > 0.99 and (track.face_count == 1).all()


def test_short_gap_is_interpolated_and_long_gap_passes_through(synthetic_mesh):
    n = 60
    short = {10, 11, 12}            # 0.12 s at 25 fps
    long_ = set(range(30, 45))      # 0.6 s
    track = assemble(synthetic_mesh, *detections(synthetic_mesh, n, missing=short | long_,
                                                 blend_fn=lambda k: k / 100), max_gap_s=0.25)
    assert track.interpolated[10:13].all() and track.interpolated.sum() == 3
    assert track.valid[10:13].all() and not track.valid[30:45].any()
    assert track.valid_fraction == pytest.approx(45 / 60)
    assert np.isnan(track.landmarks[30:45]).all() and np.isnan(track.canonical[30:45]).all()
    assert np.isnan(track.rotation[30:45]).all()
    # blendshapes stay finite: the nearest valid frame's weights (29 for 30-37, 45 for 38-44)
    np.testing.assert_allclose(track.blendshapes[30:38, 0], 0.29, atol=1e-6)
    np.testing.assert_allclose(track.blendshapes[38:45, 0], 0.45, atol=1e-6)
    assert np.isnan(track.raw_landmarks[10:13]).all()  # raw keeps what the tracker saw
    assert (track.confidence[10:13] == 0).all() and (track.face_count[10:13] == 0).all()
    # linear interpolation of the blendshapes between frames 9 and 13
    np.testing.assert_allclose(track.blendshapes[10:13, 0], [0.10, 0.11, 0.12], atol=1e-6)
    rots = poses(n)[0]
    # interpolated frames still have a sensible pose close to the truth
    np.testing.assert_allclose(track.rotation[11], rots[11] @ FLIP, atol=0.02)
    np.testing.assert_allclose(np.linalg.det(track.transforms[11, :3, :3]), 1.0, atol=1e-3)


def test_gap_at_the_start_is_never_interpolated(synthetic_mesh):
    track = assemble(synthetic_mesh, *detections(synthetic_mesh, 20, missing={0, 1}, blend_fn=lambda k: k / 100))
    assert not track.valid[:2].any() and track.valid[2:].all() and not track.interpolated.any()
    np.testing.assert_allclose(track.blendshapes[:3, 0], 0.02, atol=1e-6)


@pytest.mark.parametrize("at", [1, 8, 18])
def test_glitch_frame_gets_low_confidence_and_is_repaired(synthetic_mesh, at):
    track = assemble(synthetic_mesh, *detections(synthetic_mesh, 20, glitch={at}))
    assert track.confidence[at] < 0.5 and np.delete(track.confidence, at).min() > 0.9
    assert track.interpolated.tolist() == [k == at for k in range(20)] and track.valid.all()
    assert not np.isnan(track.raw_landmarks[at]).any()
    rots, scales, trans = poses(20)
    np.testing.assert_allclose(track.translation[at], trans[at], atol=1.0)


def test_filter_smooths_landmarks_but_raw_is_kept(synthetic_mesh):
    idx, dets = detections(synthetic_mesh, 40)
    rng = np.random.default_rng(0)
    noisy = [Detections(d.landmarks + rng.normal(0, 1.0, d.landmarks.shape).astype(np.float32),
                        d.blendshapes, d.transforms) for d in dets]
    clean = np.stack([d.landmarks[0] for d in dets])
    raw = assemble(synthetic_mesh, idx, noisy)
    smooth = assemble(synthetic_mesh, idx, noisy, filter=TemporalFilter(window_s=0.3))
    np.testing.assert_array_equal(smooth.raw_landmarks, raw.raw_landmarks)
    np.testing.assert_array_equal(raw.landmarks, raw.raw_landmarks)
    err_raw = np.abs(raw.landmarks - clean).mean()
    err_smooth = np.abs(smooth.landmarks - clean).mean()
    assert err_smooth < 0.7 * err_raw


def test_two_faces_the_chosen_one_is_kept(synthetic_mesh):
    idx, dets = detections(synthetic_mesh, 10)
    two = []
    for k, d in enumerate(dets):
        other = d.landmarks * np.float32(0.5) + np.float32([700, 100, 0])  # a smaller face at the right
        faces = [d.landmarks[0], other[0]] if k % 2 else [other[0], d.landmarks[0]]
        two.append(Detections(np.stack(faces), np.repeat(d.blendshapes, 2, 0), np.repeat(d.transforms, 2, 0)))
    big = assemble(synthetic_mesh, idx, two)
    small = assemble(synthetic_mesh, idx, two, face=1)  # second from the left
    assert (big.face_count == 2).all()
    np.testing.assert_allclose(big.landmarks, np.stack([d.landmarks[0] for d in dets]), atol=1e-4)
    assert np.nanmean(small.scale) == pytest.approx(0.5 * np.nanmean(big.scale), rel=1e-3)


def test_no_face_at_all_raises(synthetic_mesh):
    idx, dets = detections(synthetic_mesh, 5, missing=set(range(5)))
    with pytest.raises(NoFaceError, match="no face found in clip.mp4"):
        assemble(synthetic_mesh, idx, dets, source="clip.mp4")


def test_track_faces_on_blank_frames_raises_no_face(model_path):
    frames = ((k, np.zeros((96, 128, 3), np.uint8)) for k in range(3))
    with pytest.raises(NoFaceError, match="no face found in blank"):
        track_faces(frames, fps=25, width=128, height=96, model_path=model_path, source="blank")


@pytest.mark.parametrize("frames, match", [
    ([(0, np.zeros((96, 128, 3), np.uint8)), (0, np.zeros((96, 128, 3), np.uint8))], "must increase"),
    ([(0, np.zeros((90, 128, 3), np.uint8))], "expected uint8"),
    ([(0, np.zeros((96, 128, 3), np.float32))], "expected uint8"),
    ([np.zeros((96, 128, 3), np.uint8)], "pairs"),
])
def test_track_faces_rejects_malformed_frames(model_path, frames, match):
    with pytest.raises(ValueError, match=match):
        track_faces(iter(frames), fps=25, width=128, height=96, model_path=model_path)


def test_track_faces_rejects_bad_options(model_path):
    with pytest.raises(ValueError, match="fps"):
        track_faces([], fps=0, width=10, height=10, model_path=model_path)
    with pytest.raises(ValueError, match="min_confidence"):
        track_faces([], fps=25, width=10, height=10, model_path=model_path, min_confidence=2)
