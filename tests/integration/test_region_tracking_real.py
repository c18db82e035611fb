"""Tracking on a square around each face (capture.region) against whole-frame tracking, on real clips placed
into 1080p and 2160p frames made here (docs/architecture.md, "Face capture"; issue 11 section 2)."""

from __future__ import annotations

import av
import cv2
import numpy as np
import pytest

from tests.conftest import require
from vdub_studio.capture import track_faces
from vdub_studio.media import iter_frames, probe
from vdub_studio.media.decode import iter_video_frames

pytestmark = pytest.mark.integration

HDTF = "sadtalker_WDA_KatieHill_000.mp4"
OTHER = "sadtalker_WDA_AlexandriaOcasioCortez_000.mp4"
N = 60
#: Mean landmark distance (pixels of the 512 x 512 clip) of region tracking in the placed frames from
#: whole-frame tracking of the clip itself. Measured on these 60 frames: 0.99 px at 1080p and 2160p,
#: where whole-frame tracking of the same 1080p frames is 1.46 px off (the face is framed differently
#: in either picture, and MediaPipe's box around it moves with that); over all 200 frames of bench
#: picture's x264-encoded shots 0.88 (1080p) and 0.87 px (2160p) against 1.44 px whole-frame.
MEAN_TOL_PX = 1.3
#: ... and the 99th percentile (measured 4.0 px at both sizes; whole-frame at 1080p 5.8 px).
P99_TOL_PX = 5.5


def _frames(name, testdata, n=N):
    return [rgb for _, rgb in iter_frames(require(testdata / "video" / name), stop=n)]


def _placed(rgbs, frame, side, xy):
    """``rgbs`` scaled to ``side`` and pasted at ``xy`` into black frames of size ``frame``, as decoded
    YUV 4:2:0 frames (the tracker converts only what it looks at)."""
    w, h = frame
    x, y = xy
    for i, rgb in enumerate(rgbs):
        big = np.zeros((h, w, 3), np.uint8)
        big[y:y + side, x:x + side] = cv2.resize(rgb, (side, side), interpolation=cv2.INTER_CUBIC)
        yield i, av.VideoFrame.from_ndarray(big, format="rgb24").reformat(format="yuv420p")


def _track(frames, w, h, **kw):
    return track_faces(frames, fps=25.0, width=w, height=h, n_frames=None, filter=None, **kw)


@pytest.fixture(scope="module")
def reference(testdata):
    """Whole-frame tracking of the first frames of the 512 x 512 clip."""
    rgbs = _frames(HDTF, testdata)
    return rgbs, _track(enumerate(rgbs), 512, 512, regions=False)


def test_on_the_512_clip_region_tracking_is_whole_frame_tracking(testdata, reference):
    rgbs, ref = reference
    track = _track(iter_video_frames(require(testdata / "video" / HDTF), stop=N), 512, 512)
    for field in ("raw_landmarks", "blendshapes", "transforms"):
        np.testing.assert_array_equal(getattr(track, field), getattr(ref, field))


@pytest.mark.parametrize("frame, side, xy", [((1920, 1080), 700, (610, 190)),
                                             ((3840, 2160), 1400, (1220, 380))], ids=["1080p", "2160p"])
def test_region_tracking_in_a_large_frame_matches_whole_frame_tracking_of_the_clip(reference, frame, side, xy):
    rgbs, ref = reference
    track = _track(_placed(rgbs, frame, side, xy), *frame)
    assert (track.valid == ref.valid).all() and track.valid.all()
    s = side / 512
    expected = ref.raw_landmarks[:, :468, :2] * s + np.array(xy)
    d = np.linalg.norm(track.raw_landmarks[:, :468, :2] - expected, axis=-1) / s   # in the clip's pixels
    assert d.mean() < MEAN_TOL_PX and np.percentile(d, 99) < P99_TOL_PX, (d.mean(), np.percentile(d, 99))
    if frame == (1920, 1080):   # no further from the clip's landmarks than whole-frame tracking of the large frame
        whole = _track(_placed(rgbs, frame, side, xy), *frame, regions=False)
        dw = np.linalg.norm(whole.raw_landmarks[:, :468, :2] - expected, axis=-1) / s
        assert d.mean() <= dw.mean() and np.percentile(d, 99) <= np.percentile(dw, 99)
    # depth is scaled like x (by the width of the picture MediaPipe was given, then by the square's side)
    dz = np.abs(track.raw_landmarks[:, :468, 2] / s - ref.raw_landmarks[:, :468, 2])
    assert dz.mean() < MEAN_TOL_PX                                      # measured 0.72-0.74
    assert np.abs(track.blendshapes - ref.blendshapes).mean() < 0.03    # measured 0.014
    assert np.abs(track.transforms[:, :3, :3] - ref.transforms[:, :3, :3]).mean() < 0.02   # measured 0.009


def test_two_faces_side_by_side_are_both_followed(testdata, reference):
    rgbs, ref = reference
    others = _frames(OTHER, testdata, 30)
    w, h = 1920, 1080

    def frames():
        for i, (a, b) in enumerate(zip(rgbs, others)):
            big = np.zeros((h, w, 3), np.uint8)
            big[190:702, 200:712] = a
            big[190:702, 1200:1712] = b
            yield i, av.VideoFrame.from_ndarray(big, format="rgb24").reformat(format="yuv420p")

    left = _track(frames(), w, h, face=0)
    assert (left.face_count == 2).all() and left.valid.all()
    d = np.linalg.norm(left.raw_landmarks[:, :468, :2] - (ref.raw_landmarks[:30, :468, :2] + [200, 190]), axis=-1)
    assert d.mean() < MEAN_TOL_PX
    right = _track(frames(), w, h, face=1)
    assert right.valid.all() and np.nanmedian(right.raw_landmarks[:, :468, 0]) > 1200


def test_a_face_that_jumps_is_searched_for_and_found_on_the_same_frame(reference):
    rgbs, ref = reference
    w, h = 1920, 1080

    def frames():
        for i, rgb in enumerate(rgbs[:40]):
            big = np.zeros((h, w, 3), np.uint8)
            x = 100 if i < 20 else 1300   # the square around the face at frame 19 holds no face at frame 20
            big[300:812, x:x + 512] = rgb
            yield i, av.VideoFrame.from_ndarray(big, format="rgb24").reformat(format="yuv420p")

    track = _track(frames(), w, h)
    assert (track.face_count == 1).all()
    x = np.nanmedian(track.raw_landmarks[:, :468, 0], axis=1)
    assert (x[:20] < 700).all() and (x[20:] > 1300).all()
    d = np.linalg.norm(track.raw_landmarks[20:, :468, :2] - (ref.raw_landmarks[20:40, :468, :2] + [1300, 300]),
                       axis=-1)
    assert d.mean() < MEAN_TOL_PX


def test_a_frame_no_larger_than_the_landmarkers_picture_is_given_whole(testdata):
    """360 x 288: the region is the whole frame, so region tracking is whole-frame tracking, bit for bit."""
    path = require(testdata / "video" / "grid_bbaf2n.mpg")
    info = probe(path)
    whole = _track(iter_frames(path), info.width, info.height, regions=False)
    region = _track(iter_video_frames(path), info.width, info.height)
    for field in ("raw_landmarks", "blendshapes", "transforms", "valid"):
        np.testing.assert_array_equal(getattr(region, field), getattr(whole, field))


def test_the_picture_bench_times_the_tracker_apart_from_the_decoder(testdata):
    from vdub_studio.bench.picture_tracking import track_clip_fps, tracking_rates

    clip = require(testdata / "video" / "grid_bbaf2n.mpg")
    rates = tracking_rates(clip)
    assert rates["frames"] == 75 and rates["tracking_fps"] > 0 and rates["decode_fps"] > rates["tracking_fps"]
    assert track_clip_fps(clip) > 0
