"""The long-shot benchmark's pieces: the long take it dubs with, and its fresh-process retrieval figure."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from vdub_studio.bench import picture_long
from vdub_studio.media import probe
from vdub_studio.media.cuts import detect_cuts
from vdub_studio.synthesis.retrieval import solve_windowed

TESTDATA = Path(__file__).resolve().parents[2].parent / "shared" / "testdata"
DUBBER = TESTDATA / "video" / "sadtalker_WDA_AlexandriaOcasioCortez_000.mp4"


@pytest.mark.integration
@pytest.mark.skipif(not DUBBER.exists(), reason="needs the shared test clips")
def test_the_long_take_has_the_asked_length_and_no_cut(tmp_path):
    take = picture_long.long_take(tmp_path, DUBBER, 12.0)
    assert abs(probe(take).timeline_frames - 300) <= 3   # cut at a packet
    assert detect_cuts(take) == []          # a plain loop of the clip has a cut at 8 s


def test_the_retrieval_child_reports_the_windowed_solver_and_its_peak(tmp_path):
    rng = np.random.default_rng(0)
    T = np.cumsum(rng.normal(size=(120, 4)) * 30.0, axis=0)
    S = T[rng.integers(0, 120, size=300)] + rng.normal(size=(300, 4)) * 10.0
    np.savez(tmp_path / "f.npz", P_T=T, P_S=S)
    fig = picture_long._child(picture_long._RETRIEVAL_CHILD, str(tmp_path / "f.npz"), "100", what="test",
                              timeout=300)
    ref = solve_windowed(T, S, window=100)
    assert fig["method"] == "windowed" and fig["certificate"] == "lower-bound"
    assert fig["energy"] == pytest.approx(ref.energy) and fig["gap"] == pytest.approx(ref.gap)
    assert 0 < fig["start_mb"] <= fig["peak_mb"]
