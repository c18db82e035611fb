"""One pass over the target for the appearance and the occlusion test's learning (pipeline/face_frames.py):
the same results as whole converted frames read once per consumer."""

from __future__ import annotations

import numpy as np
import pytest

from tests.conftest import require

pytestmark = [pytest.mark.integration, pytest.mark.slow]

CLIP = "grid_bbaf2n.mpg"


def test_the_face_pass_gives_the_appearance_and_the_mouth_look_of_whole_frames(testdata, tracked):
    from vdub_studio.capture import canonical_mesh
    from vdub_studio.media import iter_frames
    from vdub_studio.media.decode import iter_video_frames
    from vdub_studio.pipeline.appearance import APPEARANCE_STEP
    from vdub_studio.pipeline.face_frames import face_frames
    from vdub_studio.pipeline.footage import LookLearner, detect_occlusion
    from vdub_studio.render.mouth import default_mouth_weight
    from vdub_studio.render.shot import estimate_appearance
    from vdub_studio.render.texture import TextureSpace

    path = require(testdata / "video" / CLIP)
    track = tracked(CLIP)
    mesh = canonical_mesh()
    weight = default_mouth_weight(mesh.vertices)
    common = dict(uv=mesh.uv, triangles=mesh.triangles, rest_vertices=mesh.vertices, mouth_weight=weight,
                  frame_step=APPEARANCE_STEP)
    before = estimate_appearance(lambda: iter_frames(path), track, **common)

    learner = LookLearner(track, TextureSpace.build(mesh.uv, mesh.triangles, size=256), weight, track_key="k")
    usable = track.valid & ~track.interpolated
    converted = []

    def wanted(pos, t):
        keep = bool((pos % APPEARANCE_STEP == 0 and usable[t]) or learner.wants(t))
        converted.append(keep)
        return keep

    after = estimate_appearance(lambda: face_frames(path, track, wanted, visit=learner.visit), track, **common)
    np.testing.assert_array_equal(after.albedo, before.albedo)
    np.testing.assert_array_equal(after.sh, before.sh)
    assert 0 < sum(converted) < len(converted)   # only the frames looked at were converted

    learned = learner.learned()
    assert learned is not None and learned.key == learner.key
    alone = detect_occlusion(lambda: iter_video_frames(path), track, before)   # learns in a pass of its own
    for field in ("box", "median", "spread", "known", "frames"):
        np.testing.assert_array_equal(getattr(learned.look, field), getattr(alone.look, field))


def test_a_face_box_covers_the_face_crop():
    from vdub_studio.pipeline.face_frames import face_box
    from vdub_studio.render.texture import face_crop

    rng = np.random.default_rng(1)
    for _ in range(20):
        pts = rng.uniform([-5, -5], [330, 290], (468, 2))
        frame = np.zeros((288, 360, 3), np.uint8)
        crop, _ = face_crop(frame, pts)
        x0, y0, x1, y1 = face_box(pts, 360, 288)
        base = crop.__array_interface__["data"][0] - frame.__array_interface__["data"][0]
        cy, cx = divmod(base // 3, 360)
        assert x0 <= cx and y0 <= cy and cx + crop.shape[1] <= x1 and cy + crop.shape[0] <= y1
    assert face_box(np.full((468, 2), np.nan), 360, 288) is None
