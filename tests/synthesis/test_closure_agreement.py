"""Detection, enforcement and measurement judge "closed" the same way on the same mesh.

The enforcer closes the synthesised mouth inside bilabial events; the mesh it
produces is then handed, as a face track, to the detector of closures on a
dubber's lips and to the quality metric. Over many random faces (with and
without a shape that can close the lips, with the lower lip pushed forward or
back while the lips touch) all three must find the same closures, and none
where the mouth was left open.
"""

from __future__ import annotations

import numpy as np
import pytest

from vdub_studio.core.events import EventKind, LipEvent
from vdub_studio.core.face_geometry import (
    CLOSED_RATIO, LOWER_LIP, TRACKED_CLOSED_RATIO, closed_threshold, inner_lip_gap, is_closed, track_lip_gap,
)
from vdub_studio.core.performance import ARKIT_NAMES
from vdub_studio.pipeline.metrics import closure_hit_rate
from vdub_studio.speech.events import lip_events_from_track
from vdub_studio.synthesis.enforce import enforce_events, event_frames
from vdub_studio.synthesis.face_model import synthesise_geometry

FPS = 25.0
FRAMES = 90
JAW = ARKIT_NAMES.index("jawOpen")
CLOSE = ARKIT_NAMES.index("mouthClose")


def _random_case(seed: int, synth):
    rng = np.random.default_rng(seed)
    rest = synth.rest(rng, gap=float(rng.uniform(0.15, 0.6)))
    shapes = synth.shapes(rng, rest, closer=bool(seed % 2))   # odd seeds: no shape closes the lips
    model = synth.model(rest, shapes)
    beta = synth.weights(rng, FRAMES) * 0.3
    beta[:, JAW] = rng.uniform(0.3, 0.8) + 0.15 * np.sin(np.arange(FRAMES) / rng.uniform(2.0, 5.0))
    beta[:, CLOSE] = 0.0
    # two to four closures of 2-5 frames, at least 12 frames apart and away from the ends
    n = int(rng.integers(2, 5))
    starts = 8 + np.sort(rng.choice(np.arange(0, FRAMES - 20, 12), size=n, replace=False))
    events = [LipEvent(s / FPS, (s + int(rng.integers(2, 6))) / FPS, EventKind.BILABIAL) for s in starts]
    # the lower lip pushed forward or back (a pout, a tuck) by up to 5 mm: touching lips stay closed
    depth = np.zeros((468, 3))
    depth[list(LOWER_LIP), 2] = rng.uniform(-0.5, 0.5)
    return model, beta, events, depth


def _mesh(model, res):
    mesh = synthesise_geometry(model, res.beta)
    disp = res.corrective_displacements()
    return mesh if disp is None else mesh + disp


@pytest.mark.parametrize("seed", range(24))
def test_detector_enforcer_and_metric_agree(seed, synth):
    model, beta, events, depth = _random_case(seed, synth)
    before = synthesise_geometry(model, beta) + depth
    assert not is_closed(inner_lip_gap(before)).any()          # the mouth speaks, open throughout

    res = enforce_events(model, beta, events, fps=FPS)
    mesh = _mesh(model, res) + depth
    gap = inner_lip_gap(mesh)
    np.testing.assert_allclose(res.gap, gap, atol=1e-9)        # the enforcer measures what it made
    inside = np.concatenate([event_frames(e, FPS, FRAMES) for e in events])
    assert res.closed[inside].all()                            # enforcement: closed in every event frame

    track = synth.track(mesh.astype(np.float32), np.zeros((FRAMES, len(ARKIT_NAMES)), np.float32), fps=FPS)
    seen = track_lip_gap(track)
    # Anything closed on the exact mesh is closed for the detector and for the metric too.
    exact = is_closed(seen)
    assert exact[inside].all()
    assert np.all(is_closed(seen, closed_threshold(seen))[exact])
    assert np.all(is_closed(seen, TRACKED_CLOSED_RATIO)[exact])

    # Measurement: every event is a hit, at the metric's threshold and at the exact one.
    assert closure_hit_rate(seen, events, FPS) == (1.0, [True] * len(events))
    assert closure_hit_rate(seen, events, FPS, threshold=CLOSED_RATIO, tolerance=0)[0] == 1.0
    # Detection: each enforced event is found on the mesh, and nothing else.
    found = lip_events_from_track(track)
    assert len(found) == len(events)
    for e, v in zip(events, found):
        assert v.kind is EventKind.BILABIAL and v.start < e.end and e.start < v.end

    # The untouched mesh: the metric sees no hit and the detector no closure.
    untouched = synth.track(before.astype(np.float32), np.zeros((FRAMES, len(ARKIT_NAMES)), np.float32), fps=FPS)
    assert closure_hit_rate(track_lip_gap(untouched), events, FPS)[0] == 0.0
    assert lip_events_from_track(untouched) == []
