"""Face capture on the real clips (docs/method.md section 1, issue 2 part 4)."""

from __future__ import annotations

import numpy as np
import pytest

from tests.conftest import require
from vdub_studio.capture import canonical_mesh, face_landmarker_path

pytestmark = pytest.mark.integration

CLIPS = {
    "grid_bbaf2n.mpg": (75, 360, 288),
    "grid_pwij3p.mpg": (75, 360, 288),
    "sadtalker_WDA_KatieHill_000.mp4": (200, 512, 512),
    "sadtalker_WDA_AlexandriaOcasioCortez_000.mp4": (200, 512, 512),
}


def decode_frames(path, n=None):
    import av

    out = []
    with av.open(str(path)) as c:
        for i, f in enumerate(c.decode(video=0)):
            if n is not None and i >= n:
                break
            out.append(np.ascontiguousarray(f.to_ndarray(format="rgb24")))
    return out


@pytest.mark.parametrize("name", list(CLIPS))
def test_every_frame_tracks(tracked, name):
    track = tracked(name)
    frames, width, height = CLIPS[name]
    assert (track.n_frames, track.width, track.height) == (frames, width, height)
    assert track.fps == pytest.approx(25.0)
    assert track.valid_fraction >= 0.99
    v = track.valid
    for arr in (track.landmarks, track.blendshapes, track.canonical, track.rotation, track.scale,
                track.translation, track.transforms):
        assert np.isfinite(arr[v]).all()
    assert (track.blendshapes[v] >= 0).all() and (track.blendshapes[v] <= 1).all()
    assert (track.face_count[v] >= 1).all() and (track.confidence[v & ~track.interpolated] >= 0.5).all()
    # the landmarks lie on the frame, and the face is a plausible size
    xy = track.landmarks[v, :468, :2]
    assert xy[..., 0].min() > -5 and xy[..., 0].max() < width + 5
    assert xy[..., 1].min() > -5 and xy[..., 1].max() < height + 5
    face_width_px = np.ptp(xy[..., 0], axis=1)
    assert 0.15 * width < np.median(face_width_px) < 0.9 * width
    # the pose reproduces the pixel landmarks (FaceTrack contract)
    back = track.scale[v, None, None] * np.einsum("fni,fji->fnj", track.canonical[v], track.rotation[v]) \
        + track.translation[v, None]
    np.testing.assert_allclose(back, track.landmarks[v, :468], atol=0.05 * np.nanmedian(track.scale))


@pytest.mark.parametrize("name", ["grid_bbaf2n.mpg", "sadtalker_WDA_KatieHill_000.mp4"])
def test_frontal_frame_is_close_to_the_canonical_mesh(tracked, name):
    track = tracked(name)
    mesh = canonical_mesh(face_landmarker_path())
    frontal = np.diag([1.0, -1.0, -1.0])
    dev = np.where(track.valid, np.linalg.norm(track.rotation - frontal, axis=(1, 2)), np.inf)
    t = int(np.argmin(dev))
    assert dev[t] < 0.2  # a near-frontal frame exists (angles of a few degrees)
    rms = np.sqrt(((track.canonical[t] - mesh.vertices) ** 2).sum(-1).mean())
    rigid = mesh.procrustes_ids
    rms_rigid = np.sqrt(((track.canonical[t, rigid] - mesh.vertices[rigid]) ** 2).sum(-1).mean())
    assert rms < 0.7 and rms_rigid < 0.5  # centimetres: identity differences only


@pytest.mark.parametrize("name", list(CLIPS))
def test_mouth_opening_varies_during_speech(tracked, name):
    track = tracked(name)
    gap = np.linalg.norm(track.canonical[:, 13] - track.canonical[:, 14], axis=1)  # inner lips, cm
    gap = gap[track.valid]
    assert np.nanmin(gap) < 0.3      # closures (bilabials, pauses)
    assert np.nanmax(gap) > 0.8      # open vowels
    assert np.nanstd(gap) > 0.15
    jaw = track.weights(["jawOpen"])[track.valid, 0]
    assert np.corrcoef(gap, jaw)[0, 1] > 0.5  # blendshapes agree with the geometry


def test_filter_keeps_raw_and_changes_little(tracked):
    track = tracked("grid_pwij3p.mpg")
    v = track.valid & ~track.interpolated
    diff = np.linalg.norm(track.landmarks[v] - track.raw_landmarks[v], axis=-1)
    assert 0 < np.median(diff) < 1.0  # pixels: smoothing, not distortion


def test_fast_result_path_equals_mediapipe_public_api(testdata):
    from vdub_studio.capture.landmarker import VideoLandmarker

    frames = decode_frames(require(testdata / "video" / "grid_bbaf2n.mpg"), 8)
    model = face_landmarker_path()
    with VideoLandmarker(model, fast=True) as fast, VideoLandmarker(model, fast=False) as slow:
        assert fast.uses_fast_path and not slow.uses_fast_path
        for i, rgb in enumerate(frames):
            a, b = fast.detect(rgb, 40 * i), slow.detect(rgb, 40 * i)
            assert a.count == b.count == 1
            np.testing.assert_array_equal(a.landmarks, b.landmarks)
            np.testing.assert_array_equal(a.blendshapes, b.blendshapes)
            np.testing.assert_array_equal(a.transforms, b.transforms)


def test_row_padded_frames_still_track(testdata):
    """A 360-px frame viewed out of a padded buffer (as PyAV may hand out) must not lose the face."""
    from vdub_studio.capture.landmarker import VideoLandmarker

    frames = decode_frames(require(testdata / "video" / "grid_bbaf2n.mpg"), 5)
    model = face_landmarker_path()
    with VideoLandmarker(model) as a, VideoLandmarker(model) as b:
        for i, rgb in enumerate(frames):
            padded = np.zeros((rgb.shape[0], 384, 3), np.uint8)
            padded[:, :360] = rgb
            view = padded[:, :360]
            assert not view.flags["C_CONTIGUOUS"]
            da, db = a.detect(rgb, 40 * i), b.detect(view, 40 * i)
            assert da.count == db.count == 1
            np.testing.assert_array_equal(da.landmarks, db.landmarks)


def test_choosing_the_face_by_point_gives_the_same_track(testdata, tracked):
    from vdub_studio.capture import track_clip

    ref = tracked("grid_bbaf2n.mpg")
    centre = np.nanmean(ref.landmarks[0, :468, :2], axis=0)
    again = track_clip(require(testdata / "video" / "grid_bbaf2n.mpg"), face=(0, *centre))
    np.testing.assert_allclose(again.landmarks, ref.landmarks, atol=1e-3)


def test_capture_bench_reports_its_figures(testdata):
    from vdub_studio.bench import BENCHMARKS, load

    assert BENCHMARKS["capture"] == "vdub_studio.bench.capture"
    require(testdata / "video" / "grid_bbaf2n.mpg")
    out = load("capture").run(testdata=testdata, repeats=1, clips=("grid_bbaf2n.mpg", "absent.mp4"))
    clip = out["clips"]["grid_bbaf2n.mpg"]
    assert out["missing"] == ["absent.mp4"] and clip["frames"] == 75
    assert out["tracking_fps_min"] == clip["tracking_fps"] > 0
    assert out["valid_fraction_min"] == clip["valid_fraction"] >= 0.99
    assert clip["ratio_vs_decode"] == pytest.approx(clip["tracking_fps"] / clip["decode_fps"], rel=0.01)


def test_two_real_faces_side_by_side_the_chosen_one_is_captured(testdata):
    """Two speakers in one frame: each choice captures its own speaker throughout."""
    from vdub_studio.capture import track_faces

    left = decode_frames(require(testdata / "video" / "grid_bbaf2n.mpg"))
    right = decode_frames(require(testdata / "video" / "grid_pwij3p.mpg"))
    frames = [np.ascontiguousarray(np.hstack([a, b])) for a, b in zip(left, right)]

    def run(face):
        return track_faces(enumerate(frames), fps=25, width=720, height=288, face=face)

    lt, rt = run(0), run((540.0, 150.0))
    for track in (lt, rt):
        assert track.valid_fraction >= 0.99 and (track.face_count == 2).mean() >= 0.99
    assert np.nanmax(lt.landmarks[..., 0]) < 360 < np.nanmin(rt.landmarks[..., 0])
    ref = track_faces(enumerate(right), fps=25, width=360, height=288)  # the right speaker alone
    dy = np.abs(rt.landmarks[..., 1] - ref.landmarks[..., 1])
    assert np.nanmedian(dy) < 1.0 and np.nanmax(dy) < 10.0  # same face, pixels apart at most
    gap = np.linalg.norm(rt.canonical[:, 13] - rt.canonical[:, 14], axis=1)
    gap_ref = np.linalg.norm(ref.canonical[:, 13] - ref.canonical[:, 14], axis=1)
    assert np.corrcoef(gap, gap_ref)[0, 1] > 0.95


@pytest.mark.parametrize("name", ["grid_bbaf2n.mpg", "sadtalker_WDA_KatieHill_000.mp4"])
def test_track_clip_sees_every_decoded_frame(testdata, tracked, name):
    """``track_clip`` (decoding through vdub_studio.media) equals tracking a plain PyAV decode."""
    from vdub_studio.capture import track_faces

    frames = decode_frames(require(testdata / "video" / name))
    h, w = frames[0].shape[:2]
    plain = track_faces(enumerate(frames), fps=25, width=w, height=h)
    clip = tracked(name)
    assert clip.n_frames == plain.n_frames
    np.testing.assert_allclose(clip.raw_landmarks, plain.raw_landmarks, atol=1e-3)


@pytest.mark.parametrize("name", ["grid_bbaf2n.mpg", "sadtalker_WDA_KatieHill_000.mp4"])
def test_both_camera_models_reproject_the_canonical_mesh(tracked, name):
    from vdub_studio.capture.camera import project_pose, project_tracker

    track = tracked(name)
    mesh = canonical_mesh(face_landmarker_path())
    v = track.valid
    face_px = np.median(np.ptp(track.landmarks[v, :468, 0], axis=1))
    persp = project_tracker(mesh.vertices, track.transforms[v], track.width, track.height)
    ortho = project_pose(mesh.vertices, track.rotation[v], track.scale[v], track.translation[v])[..., :2]
    for proj in (persp, ortho):
        err = np.linalg.norm(proj - track.landmarks[v, :468, :2], axis=-1).mean()
        assert err < 0.05 * face_px  # the neutral mesh lands on the face (expression aside)


def test_blanked_frames_short_gap_filled_long_gap_passed_through(testdata):
    from vdub_studio.capture import track_faces

    frames = decode_frames(require(testdata / "video" / "sadtalker_WDA_KatieHill_000.mp4"), 100)
    blank_short, blank_long = range(10, 13), range(40, 60)
    for t in (*blank_short, *blank_long):
        frames[t] = np.zeros_like(frames[t])
    track = track_faces(enumerate(frames), fps=25, width=512, height=512)
    assert track.interpolated[10:13].all() and track.valid[10:13].all()
    assert (track.face_count[10:13] == 0).all() and (track.face_count[40:60] == 0).all()
    assert not track.valid[40:60].any() and np.isnan(track.landmarks[40:60]).all()
    others = np.ones(100, bool)
    others[10:13] = others[40:60] = False
    assert track.valid[others].mean() >= 0.99
    # the filled frames lie between their neighbours
    nose = track.landmarks[:, 4, :2]
    lo, hi = np.minimum(nose[9], nose[13]) - 1, np.maximum(nose[9], nose[13]) + 1
    assert ((nose[10:13] >= lo) & (nose[10:13] <= hi)).all()


def test_find_faces_orders_left_to_right_and_matches_the_choice(testdata):
    from vdub_studio.capture import find_faces, track_faces

    left = decode_frames(require(testdata / "video" / "grid_bbaf2n.mpg"), 3)
    right = decode_frames(require(testdata / "video" / "grid_pwij3p.mpg"), 3)
    frames = [np.ascontiguousarray(np.hstack([a, b])) for a, b in zip(left, right)]
    boxes = find_faces(frames[0])
    assert boxes.shape == (2, 4) and boxes[0, 2] < 360 < boxes[1, 0]
    centre = (boxes[1, :2] + boxes[1, 2:]) / 2
    track = track_faces(enumerate(frames), fps=25, width=720, height=288, face=(0, *centre))
    assert np.nanmin(track.landmarks[..., 0]) > 360
    assert find_faces(np.zeros((64, 64, 3), np.uint8)).shape == (0, 4)
