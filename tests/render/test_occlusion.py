"""The occluder test (render/occlusion.py) on small images it makes itself."""

import numpy as np
import pytest

from vdub_studio.render.occlusion import MouthLook, find_occluder, keep_original, learn_mouth_look

RNG = np.random.default_rng(3)


def _skin(h=40, w=40):
    """A smooth skin-like gradient with a little noise, RGB in [0, 1]."""
    y, x = np.mgrid[0:h, 0:w]
    base = np.stack([0.75 + 0.002 * x, 0.55 + 0.002 * y, 0.45 + 0 * x], axis=-1)
    return np.clip(base + 0.01 * RNG.standard_normal((h, w, 3)), 0, 1).astype(np.float32)


def test_the_look_is_learned_again_without_the_occluded_frames():
    box = (0, 0, 40, 40)
    clean = [(_skin(), np.ones((40, 40), bool)) for _ in range(10)]
    covered = []
    for _ in range(4):
        t = _skin()
        t[5:35, 5:35] = [0.1, 0.1, 0.4]   # most of the region is something else
        covered.append((t, np.ones((40, 40), bool)))
    look = learn_mouth_look(clean + covered, box)
    assert look.frames == 10 and look.known.all()
    np.testing.assert_allclose(look.median, np.median([c[0] for c in clean], axis=0), atol=0.02)
    with pytest.raises(ValueError, match="at least one"):
        learn_mouth_look([], box)
    with pytest.raises(ValueError, match="the box is"):
        learn_mouth_look(clean[:1], (0, 0, 10, 10))


def _square():
    """A 2-triangle mesh over pixels 10..50 whose texels are the look's box pixel for pixel."""
    v = np.array([[10.0, 10.0, 0.0], [50.0, 10.0, 0.0], [50.0, 50.0, 0.0], [10.0, 50.0, 0.0]])
    tex = np.array([[100.0, 200.0], [140.0, 200.0], [140.0, 240.0], [100.0, 240.0]])
    return v, tex, np.array([[0, 1, 2], [0, 2, 3]])


def test_an_occluder_is_found_kept_and_nothing_else():
    skin = _skin()
    look = MouthLook(box=(100, 200, 140, 240), median=skin, spread=np.full((40, 40), 0.01, np.float32),
                     known=np.ones((40, 40), bool), frames=10)
    frame = np.zeros((64, 64, 3), np.uint8)
    frame[10:50, 10:50] = np.round(skin * 255).astype(np.uint8)
    v, tex, tris = _square()
    assert find_occluder(frame, v, tex, tris, look).share == 0.0
    brighter = np.clip(frame.astype(int) + 12, 0, 255).astype(np.uint8)   # the light changed, nothing covers
    assert find_occluder(brighter, v, tex, tris, look).share == 0.0
    hand = frame.copy()
    yy, xx = np.mgrid[0:64, 0:64]
    blob = (xx - 40) ** 2 / 81 + (yy - 30) ** 2 / 144 <= 1          # an ellipse over the right side
    hand[blob] = (RNG.random((blob.sum(), 3)) * [60, 60, 200]).astype(np.uint8)   # textured, dark blue
    occ = find_occluder(hand, v, tex, tris, look)
    kept = occ.full((64, 64))
    assert 0.1 < occ.share < 0.3 and kept[blob].all()
    import cv2

    from vdub_studio.render.occlusion import MARGIN_PX, UNJUDGED_REACH_PX

    far = cv2.distanceTransform((~blob).astype(np.uint8), cv2.DIST_L2, 5)
    assert far[kept].max() <= MARGIN_PX + UNJUDGED_REACH_PX + 1   # a margin around it, nothing further
    composite = np.full_like(hand, 7)
    out = keep_original(composite, hand, occ)
    assert np.array_equal(out[blob], hand[blob]) and (out[~kept] == 7).all()


def test_lips_rolled_in_show_the_actors_own_skin_and_are_no_occluder():
    skin = _skin()
    lips = skin.copy()
    lips[15:27, 8:32] = [0.62, 0.16, 0.2]   # a red lip band in the actor's usual look
    look = MouthLook(box=(100, 200, 140, 240), median=lips, spread=np.full((40, 40), 0.01, np.float32),
                     known=np.ones((40, 40), bool), frames=10)
    v, tex, tris = _square()
    frame = np.zeros((64, 64, 3), np.uint8)
    frame[10:50, 10:50] = np.round(lips * 255).astype(np.uint8)
    assert find_occluder(frame, v, tex, tris, look).share == 0.0
    pressed = frame.copy()
    pressed[25:37, 18:42] = np.round(skin[15:27, 8:32] * 255).astype(np.uint8)   # the band shows skin now
    assert find_occluder(pressed, v, tex, tris, look).share == 0.0
    covered = frame.copy()
    covered[25:37, 18:42] = [40, 40, 160]                                         # something blue in front
    assert find_occluder(covered, v, tex, tris, look).share > 0.1
