"""Closure enforcement measured on the synthesised mesh."""

from __future__ import annotations

import numpy as np
import pytest

from vdub_studio.core.events import EventKind, LipEvent
from vdub_studio.core.performance import ARKIT_NAMES, MOUTH_NAMES
from vdub_studio.synthesis.enforce import closure_corrective, enforce_events, event_frames
from vdub_studio.synthesis.face_model import synthesise_geometry
from vdub_studio.core.face_geometry import CLOSED_RATIO, gap_operator, inner_lip_gap

FPS = 25.0
JAW = ARKIT_NAMES.index("jawOpen")
CLOSE = ARKIT_NAMES.index("mouthClose")
ROLL = ARKIT_NAMES.index("mouthRollLower")


def measured_gap(model, res):
    """The gap measured independently on the full mesh (weights plus corrective)."""
    mesh = synthesise_geometry(model, res.beta)
    disp = res.corrective_displacements()
    if disp is not None:
        mesh = mesh + disp
    return inner_lip_gap(mesh)


@pytest.fixture
def talking(rng, synth):
    """A model whose rest lips are parted and a speaking curve set (jaw open 0.3-0.7)."""
    rest = synth.rest(rng, gap=0.3)
    shapes = synth.shapes(rng, rest)
    beta = synth.weights(rng, 100) * 0.3
    beta[:, JAW] = 0.3 + 0.4 * np.abs(np.sin(np.arange(100) / 4.0))
    beta[:, CLOSE] = 0.0
    return rest, shapes, beta


def test_closure_interval_is_closed_at_every_frame(synth, talking):
    rest, shapes, beta = talking
    model = synth.model(rest, shapes)
    assert np.all(inner_lip_gap(synthesise_geometry(model, beta)) > 0.1)   # wide open before
    events = [LipEvent(0.8, 1.0), LipEvent(2.0, 2.04), LipEvent(3.0, 3.3, label="m")]
    res = enforce_events(model, beta, events, fps=FPS, window_frames=3)
    inside = np.concatenate([event_frames(e, FPS, 100) for e in events])
    assert inside.tolist() == [20, 21, 22, 23, 24, 50, 75, 76, 77, 78, 79, 80, 81]
    gap = measured_gap(model, res)
    assert np.all(gap[inside] <= CLOSED_RATIO), gap[inside]
    np.testing.assert_allclose(res.gap, gap, atol=1e-9)
    assert res.enforced[inside].all() and res.enforced.sum() == len(inside)
    assert not res.uses_corrective
    # Far from every interval (more than window_frames away) nothing changes.
    near = np.zeros(100, bool)
    for t in inside:
        near[max(t - 3, 0): t + 4] = True
    np.testing.assert_array_equal(res.beta[~near], beta[~near])
    # The ramp frames move part of the way: between the original and the closed gap.
    g0 = inner_lip_gap(synthesise_geometry(model, beta))
    assert gap[19] < g0[19] and gap[19] > gap[20]
    assert gap[17] < g0[17] and res.weight[17] < res.weight[18] < res.weight[19] < 1.0
    assert res.kind[22] == "bilabial" and res.kind[0] == ""
    # Only mouth weights are changed, within [0, 1].
    not_m = [j for j, n in enumerate(ARKIT_NAMES) if n not in MOUTH_NAMES]
    np.testing.assert_array_equal(res.beta[:, not_m], beta[:, not_m])
    assert res.beta.min() >= 0 and res.beta.max() <= 1


def test_already_closed_frames_are_left_alone(synth, talking):
    rest, shapes, beta = talking
    model = synth.model(rest, shapes)
    beta = beta.copy()
    beta[:, JAW] = 0.0
    beta[:, CLOSE] = 1.0            # lips pressed together (gap negative)
    res = enforce_events(model, beta, [LipEvent(1.0, 1.5)], fps=FPS)
    np.testing.assert_array_equal(res.beta, beta)


def test_strength_scales_the_enforcement(synth, talking):
    rest, shapes, beta = talking
    model = synth.model(rest, shapes)
    full = enforce_events(model, beta, [LipEvent(1.0, 1.4)], fps=FPS)
    half = enforce_events(model, beta, [LipEvent(1.0, 1.4, strength=0.5)], fps=FPS)
    g0 = inner_lip_gap(synthesise_geometry(model, beta))
    np.testing.assert_allclose(half.gap[25:35], 0.5 * (g0[25:35] + full.gap[25:35]), atol=1e-9)


def test_weights_alone_cannot_close_so_the_corrective_does(rng, synth, talking):
    rest, _, beta = talking
    shapes = synth.shapes(rng, rest, closer=False)    # no shape closes the parted rest lips
    model = synth.model(rest, shapes)
    res = enforce_events(model, beta, [LipEvent(1.0, 1.4)], fps=FPS)
    assert res.uses_corrective
    gap = measured_gap(model, res)
    assert np.all(gap[25:35] <= CLOSED_RATIO), gap[25:35]
    assert np.all(res.corrective_amount[:22] == 0) and np.all(res.corrective_amount[38:] == 0)
    assert res.corrective_displacements().shape == (100, 468, 3)
    # The corrective is smooth around the mouth: it moves the lips, not the forehead.
    c = res.corrective_shape
    assert np.abs(c[rest[:, 1] > 4.0]).max() < 0.05 * np.abs(c).max()


def test_geometric_corrective_when_no_shape_moves_the_lips(synth, rng):
    rest = synth.rest(rng, gap=0.4)
    model = synth.model(rest, np.zeros((52, 468, 3)))
    c = closure_corrective(model)
    assert (gap_operator() * c).sum() == pytest.approx(-1.0)
    res = enforce_events(model, np.zeros((30, 52)), [LipEvent(0.4, 0.6)], fps=FPS)
    assert res.uses_corrective
    gap = measured_gap(model, res)
    assert np.all(gap[10:15] <= CLOSED_RATIO) and gap[0] > 0.05


def test_labiodental_brings_the_lower_lip_to_the_upper_teeth(synth, talking):
    rest, shapes, beta = talking
    model = synth.model(rest, shapes)
    ev = LipEvent(1.0, 1.2, kind=EventKind.LABIODENTAL, label="f")
    res = enforce_events(model, beta, [ev], fps=FPS)
    gap = measured_gap(model, res)
    assert np.all(np.abs(gap[25:30] - 0.03) < 0.005), gap[25:30]
    assert np.all(res.beta[25:30, ROLL] >= 0.3 - 1e-12)
    assert np.all(res.beta[25:30, ARKIT_NAMES.index("mouthUpperUpLeft")] >= 0.15 - 1e-12)
    assert res.kind[26] == "labiodental"


def test_bilabial_wins_over_an_overlapping_labiodental(synth, talking):
    rest, shapes, beta = talking
    model = synth.model(rest, shapes)
    evs = [LipEvent(1.0, 1.2, kind=EventKind.LABIODENTAL), LipEvent(1.0, 1.2)]
    res = enforce_events(model, beta, evs, fps=FPS)
    assert np.all(res.gap[25:30] <= CLOSED_RATIO)


def test_event_frames_rounding():
    assert event_frames(LipEvent(0.8, 1.0), 25, 100).tolist() == [20, 21, 22, 23, 24]
    assert event_frames(LipEvent(0.81, 0.83), 25, 100).tolist() == [20]      # shorter than a frame
    assert event_frames(LipEvent(3.9, 4.5), 25, 100).tolist() == [97, 98, 99]
    assert event_frames(LipEvent(5.0, 6.0), 25, 100).tolist() == []


def test_inputs_are_not_modified_and_results_are_read_only(synth, talking):
    rest, shapes, beta = talking
    model = synth.model(rest, shapes)
    b = beta.copy()
    res = enforce_events(model, beta, [LipEvent(1.0, 1.2)], fps=FPS)
    np.testing.assert_array_equal(beta, b)
    with pytest.raises(ValueError):
        res.beta[0, 0] = 0.0
    with pytest.raises(ValueError, match="columns|shape"):
        enforce_events(model, beta[:, :5], [], fps=FPS)


def test_a_window_re_solved_alone_equals_the_full_run(synth, talking):
    rest, shapes, beta = talking
    model = synth.model(rest, shapes)
    events = [LipEvent(0.8, 1.0), LipEvent(1.3, 1.4, kind=EventKind.LABIODENTAL), LipEvent(3.0, 3.3)]
    full = enforce_events(model, beta, events, fps=FPS)
    for a, b in ((18, 40), (22, 23), (0, 100), (60, 90)):
        part = enforce_events(model, beta[a:b], events, fps=FPS, first_frame=a)
        np.testing.assert_array_equal(part.beta, full.beta[a:b])
        np.testing.assert_array_equal(part.enforced, full.enforced[a:b])
        np.testing.assert_array_equal(part.weight, full.weight[a:b])
        np.testing.assert_allclose(part.gap, full.gap[a:b], atol=1e-12)


def test_frames_without_a_face_pass_through(synth, talking):
    rest, shapes, beta = talking
    model = synth.model(rest, shapes)
    beta = beta.copy()
    beta[21] = np.nan
    res = enforce_events(model, beta, [LipEvent(0.8, 1.0)], fps=FPS)
    assert np.isnan(res.beta[21]).all() and np.isnan(res.gap[21])
    assert np.all(res.gap[[20, 22, 23, 24]] <= CLOSED_RATIO)


def test_cancelling_stops_the_enforcement(synth, talking):
    from vdub_studio.core.errors import Cancelled
    from vdub_studio.core.progress import Progress

    rest, shapes, beta = talking
    p = Progress()
    p.cancel()
    with pytest.raises(Cancelled):
        enforce_events(synth.model(rest, shapes), beta, [LipEvent(0.8, 1.0)], fps=FPS, progress=p)


@pytest.mark.parametrize("window", [0, 1, 3, 5])
def test_moving_an_event_changes_only_the_frames_the_editor_refreshes(synth, talking, window):
    from vdub_studio.core.commands import RAMP_WINDOWS

    rest, shapes, beta = talking
    model = synth.model(rest, shapes)
    before, after = LipEvent(0.8, 1.0), LipEvent(0.88, 1.2)
    a = enforce_events(model, beta, [before, LipEvent(3.0, 3.2)], fps=FPS, window_frames=window)
    b = enforce_events(model, beta, [after, LipEvent(3.0, 3.2)], fps=FPS, window_frames=window)
    pad = RAMP_WINDOWS * max(window, 1)                 # core.commands.Document.frames_of
    lo, hi = int(np.floor(before.start * FPS)) - pad, int(np.ceil(after.end * FPS)) + pad
    changed = np.flatnonzero(np.any(a.beta != b.beta, axis=1))
    assert changed.size and lo <= changed.min() and changed.max() < hi
