"""Frames whose tracked lips the face model cannot explain (pipeline/footage.py disturbed_frames)."""

from types import SimpleNamespace

import numpy as np
import pytest

from vdub_studio.core.face_geometry import LIP_INDICES
from vdub_studio.pipeline.footage import disturbed_frames
from vdub_studio.synthesis.face_model import fit_face_model

pytestmark = pytest.mark.integration


@pytest.mark.parametrize("name", ["grid_bbaf2n.mpg", "sadtalker_WDA_KatieHill_000.mp4"])
def test_lips_pulled_off_by_something_are_found_and_clean_frames_are_not(tracked, name):
    track = tracked(name)
    model = fit_face_model(track)
    assert not disturbed_frames(track, model).any()   # a clean shot: nothing
    canon = np.array(track.canonical)
    rng = np.random.default_rng(0)
    pulled = [20, 21, 22, 40]
    lips = list(LIP_INDICES)
    for t in pulled:   # landmarks dragged off the lips by 2-4 mm, as by a hand over the mouth
        canon[t, lips] += rng.normal(0.0, 0.3, (len(lips), 3))
    fake = SimpleNamespace(valid=track.valid, interpolated=track.interpolated, canonical=canon,
                           weights=track.weights)
    assert np.flatnonzero(disturbed_frames(fake, model)).tolist() == pulled
