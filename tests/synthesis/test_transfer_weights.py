"""Weight transfer: paper Eq. 2 and Eq. 3, gains, expressiveness, overrides, distribution matching."""

from __future__ import annotations

import json

import numpy as np
import pytest

from vdub_studio.core.performance import ARKIT_NAMES, MOUTH_NAMES
from vdub_studio.synthesis.transfer import CurveOverride, match_quantiles, transfer_weights

M = [ARKIT_NAMES.index(n) for n in MOUTH_NAMES]
NOT_M = [j for j in range(len(ARKIT_NAMES)) if j not in M]
JAW = ARKIT_NAMES.index("jawOpen")


@pytest.fixture
def pair(rng):
    n = 80
    actor = rng.uniform(0.2, 0.5, size=(n, 52))
    dubber = rng.uniform(0.1, 0.6, size=(n, 52))
    actor[17, M] = 0.05       # the actor's most neutral mouth
    dubber[42, M] = 0.02      # the dubber's
    return actor, dubber


def test_eq3_maps_the_dubbers_neutral_frame_onto_the_actors(pair):
    actor, dubber = pair
    r = transfer_weights(actor, dubber)
    assert r.actor_rest_frame == 17 and r.dubber_rest_frame == 42
    np.testing.assert_array_equal(r.corrected[42, M], actor[17, M])
    np.testing.assert_allclose(r.final[42, M], actor[17, M], atol=1e-15)
    expected = dubber[:, M] - dubber[42, M] + actor[17, M]
    np.testing.assert_allclose(r.corrected[:, M], expected, atol=1e-15)
    np.testing.assert_allclose(r.final[:, M], np.clip(expected, 0, 1), atol=1e-15)


def test_eq2_takes_non_mouth_curves_from_the_actor(pair):
    actor, dubber = pair
    r = transfer_weights(actor, dubber)
    np.testing.assert_array_equal(r.final[:, NOT_M], actor[:, NOT_M])
    np.testing.assert_array_equal(r.raw, dubber)


def test_rest_frame_ignores_non_mouth_curves(pair):
    actor, dubber = pair
    actor = actor.copy()
    actor[5, NOT_M] = 0.0     # eyes and brows at rest, mouth not: not the most neutral mouth
    actor[5, M] = 0.3
    assert transfer_weights(actor, dubber).actor_rest_frame == 17


def test_results_are_clipped_and_inputs_untouched(pair):
    actor, dubber = pair
    a0, d0 = actor.copy(), dubber.copy()
    r = transfer_weights(actor, dubber, expressiveness=5.0)
    assert r.final.min() >= 0.0 and r.final.max() <= 1.0
    np.testing.assert_array_equal(actor, a0)
    np.testing.assert_array_equal(dubber, d0)
    with pytest.raises(ValueError):
        r.final[0, 0] = 1.0


def test_expressiveness_scales_deviation_from_rest(pair):
    actor, dubber = pair
    base = transfer_weights(actor, dubber)
    rest = actor[17, M]
    half = transfer_weights(actor, dubber, expressiveness=0.5)
    np.testing.assert_allclose(half.final[:, M], np.clip(rest + 0.5 * (base.corrected[:, M] - rest), 0, 1))
    zero = transfer_weights(actor, dubber, expressiveness=0.0)
    np.testing.assert_allclose(zero.final[:, M], np.broadcast_to(rest, zero.final[:, M].shape))
    np.testing.assert_array_equal(zero.final[:, NOT_M], actor[:, NOT_M])


def test_gains_per_curve(pair):
    actor, dubber = pair
    base = transfer_weights(actor, dubber)
    r = transfer_weights(actor, dubber, gains={"jawOpen": 0.5, "browInnerUp": 0.0})
    rest = actor[17]
    np.testing.assert_allclose(r.final[:, JAW], rest[JAW] + 0.5 * (base.corrected[:, JAW] - rest[JAW]))
    brow = ARKIT_NAMES.index("browInnerUp")
    np.testing.assert_allclose(r.final[:, brow], rest[brow])
    other = ARKIT_NAMES.index("mouthFunnel")
    np.testing.assert_array_equal(r.final[:, other], base.final[:, other])
    with pytest.raises(ValueError, match="jawopen"):
        transfer_weights(actor, dubber, gains={"jawopen": 2.0})
    with pytest.raises(ValueError, match=">= 0"):
        transfer_weights(actor, dubber, gains={"jawOpen": -1.0})


def test_overrides_linear_and_hold(pair):
    actor, dubber = pair
    base = transfer_weights(actor, dubber)
    lin = CurveOverride("jawOpen", [(30, 0.8), (10, 0.0)])
    hold = CurveOverride("mouthPucker", [(5, 0.4), (8, 0.9), (12, 0.1)], interpolation="hold")
    r = transfer_weights(actor, dubber, overrides=[lin, hold])
    np.testing.assert_allclose(r.final[10:31, JAW], np.linspace(0.0, 0.8, 21))
    np.testing.assert_array_equal(r.final[:10, JAW], base.final[:10, JAW])
    np.testing.assert_array_equal(r.final[31:, JAW], base.final[31:, JAW])
    pk = ARKIT_NAMES.index("mouthPucker")
    assert r.final[5:13, pk].tolist() == [0.4, 0.4, 0.4, 0.9, 0.9, 0.9, 0.9, 0.1]
    np.testing.assert_array_equal(r.final[13:, pk], base.final[13:, pk])
    assert r.overrides == (lin, hold)


def test_override_is_plain_json_data():
    o = CurveOverride("jawOpen", [(3, 0.25), (9, 1.0)], interpolation="hold")
    d = json.loads(json.dumps(o.to_dict()))
    assert d == {"name": "jawOpen", "keys": [[3, 0.25], [9, 1.0]], "interpolation": "hold"}
    assert CurveOverride.from_dict(d) == o
    with pytest.raises(ValueError, match="outside"):
        CurveOverride("jawOpen", [(1, 1.5)])
    with pytest.raises(ValueError, match="interpolation"):
        CurveOverride("jawOpen", [(1, 0.5)], interpolation="cubic")
    with pytest.raises(ValueError, match="two keys"):
        CurveOverride("jawOpen", [(1, 0.5), (1, 0.2)])


def test_match_quantiles_reproduces_the_reference_distribution(rng):
    src = rng.normal(size=500) * 3 + 10
    ref = rng.uniform(0.0, 0.2, size=500)
    out = match_quantiles(src, ref)
    np.testing.assert_allclose(np.sort(out), np.sort(ref), atol=1e-12)
    assert np.all(np.diff(out[np.argsort(src)]) >= 0)  # monotone


def test_distribution_matching_brings_dubber_curves_to_the_actors_range(rng):
    n = 400
    actor = np.zeros((n, 52))
    dubber = np.zeros((n, 52))
    actor[:, JAW] = 0.3 * rng.random(n)          # a reserved actor
    dubber[:, JAW] = 0.9 * rng.random(n)         # an expressive dubber
    plain = transfer_weights(actor, dubber)
    matched = transfer_weights(actor, dubber, match_distribution=True)
    assert plain.final[:, JAW].max() > 0.8
    assert matched.final[:, JAW].max() <= 0.3 + 1e-9
    np.testing.assert_allclose(np.sort(matched.corrected[:, JAW]), np.sort(actor[:, JAW]), atol=0.02)
    # Timing follows the dubber: the matched curve is a monotone function of the raw one.
    order = np.argsort(dubber[:, JAW])
    assert np.all(np.diff(matched.final[order, JAW]) >= -1e-12)


def test_uncovered_frames_keep_the_actor(pair):
    actor, dubber = pair
    cov = np.ones(len(actor), bool)
    cov[60:] = False
    r = transfer_weights(actor, dubber, coverage=cov, expressiveness=0.7)
    np.testing.assert_array_equal(r.final[60:], actor[60:])
    assert not np.allclose(r.final[:60, M], actor[:60, M])


def test_input_validation(pair):
    actor, dubber = pair
    with pytest.raises(ValueError, match="shape"):
        transfer_weights(actor, dubber[:10])
    with pytest.raises(ValueError, match="mouthOpen"):
        transfer_weights(actor, dubber, mouth=("mouthOpen",))
    with pytest.raises(ValueError, match="override"):
        transfer_weights(actor, dubber, overrides=[CurveOverride("jaw", [(0, 0.1)])])


def test_dubber_rest_from_the_whole_clip(pair, rng):
    from vdub_studio.synthesis.transfer import rest_weights

    actor, dubber = pair
    whole = np.vstack([dubber, np.full((5, 52), 0.01)])       # most neutral frame not mapped
    rest = rest_weights(whole)
    np.testing.assert_array_equal(rest, np.full(52, 0.01))
    r = transfer_weights(actor, dubber, dubber_rest=rest)
    assert r.dubber_rest_frame == -1
    np.testing.assert_allclose(r.corrected[:, M], dubber[:, M] - 0.01 + actor[17, M], atol=1e-15)
    with pytest.raises(ValueError, match="dubber_rest"):
        transfer_weights(actor, dubber, dubber_rest=rest[:10])


def test_frames_without_a_face(pair):
    actor, dubber = pair
    actor, dubber = actor.copy(), dubber.copy()
    actor[3] = np.nan           # the actor's face was lost
    dubber[50] = np.nan         # the dubber's face was lost
    r = transfer_weights(actor, dubber)
    assert np.isnan(r.final[3]).all()
    np.testing.assert_array_equal(r.final[50], actor[50])   # not covered: the actor's own motion
    assert not r.coverage[50] and r.coverage[3]
    assert np.isfinite(np.delete(r.final, 3, axis=0)).all()


def test_limit_to_actor_range_keeps_the_actors_range_and_caps_extrapolation():
    from vdub_studio.synthesis.transfer import limit_to_actor_range

    rng = np.random.default_rng(3)
    actor = np.column_stack([rng.uniform(0, 0.2, 200), rng.uniform(0, 0.9, 200)])
    dub = np.column_stack([np.linspace(0, 1, 50), np.linspace(0, 1, 50)])
    out = limit_to_actor_range(dub, actor, columns=[0], factor=1.5)
    lim = 1.5 * np.percentile(actor[:, 0], 99)
    assert np.all(out[:, 0] <= lim + 1e-12)
    inside = dub[:, 0] <= 0.7 * lim
    assert np.array_equal(out[inside, 0], dub[inside, 0])  # the actor's own range is untouched
    assert np.all(np.diff(out[:, 0]) >= 0)  # monotone
    assert np.array_equal(out[:, 1], dub[:, 1])  # other columns untouched
    assert np.array_equal(limit_to_actor_range(dub, actor, columns=[0], factor=0), dub)
