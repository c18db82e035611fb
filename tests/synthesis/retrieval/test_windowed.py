"""The windowed solver for long shots against the exact one: the proven bound holds, memory stays per block."""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest

from vdub_studio.core.errors import VdubError
from vdub_studio.synthesis.retrieval import (
    retrieval_energy,
    solve_dense,
    solve_retrieval,
    solve_windowed,
)

from walks import BACKENDS, _walk


def _pair(seed, n, f, k=4):
    rng = np.random.default_rng(seed)
    scale = float(rng.choice([30.0, 100.0, 400.0]))
    T = _walk(rng, n, k, scale)
    # the synthesised mouth replays pieces of the target with noise, as a dub of the actor's own mouth does
    starts = rng.integers(0, n - 10, size=f // 10 + 1)
    S = np.concatenate([T[s: s + 10] for s in starts])[:f] + rng.normal(size=(f, k)) * scale * 0.3
    return T, S


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("seed", range(12))
def test_windowed_energy_is_within_its_proven_gap_of_the_optimum(seed, backend):
    T, S = _pair(seed, 60 + 7 * seed, 150 + 11 * seed)
    window = [20, 33, 50, 80][seed % 4]
    r = solve_windowed(T, S, window=window, margin=[0, 3, 8][seed % 3], backend=backend)
    opt = solve_dense(T, S).energy
    assert r.method == "windowed" and r.certificate == "lower-bound"
    assert r.lower_bound <= opt * (1 + 1e-9)           # a lower bound of the global optimum
    assert r.energy >= opt * (1 - 1e-9)                # a real retrieval: not below the optimum
    assert r.energy - opt <= r.gap * r.energy + 1e-6 * opt   # the stated bound holds
    assert r.gap == pytest.approx((r.energy - r.lower_bound) / r.energy)
    assert r.energy == pytest.approx(retrieval_energy(T, S, r.indices))
    assert r.gap < 0.05                                # a handful of seams in a long shot cost little


def test_seams_are_re_solved_and_never_raise_the_energy():
    T, S = _pair(3, 120, 400)
    stitched = solve_windowed(T, S, window=50, margin=0)
    joined = solve_windowed(T, S, window=50, margin=10)
    assert joined.energy <= stitched.energy * (1 + 1e-12)
    assert joined.lower_bound == pytest.approx(stitched.lower_bound)
    assert joined.gap <= stitched.gap + 1e-12


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_window_covering_the_shot_is_the_exact_solver(backend):
    T, S = _pair(5, 80, 120)
    r = solve_windowed(T, S, window=120, backend=backend)
    exact = solve_retrieval(T, S, backend=backend)
    np.testing.assert_array_equal(r.indices, exact.indices)
    assert r.certificate == "global-optimum" and r.gap == 0.0 and r.energy == exact.energy


def test_bad_window_or_margin_is_refused():
    T, S = _pair(0, 30, 40)
    with pytest.raises(VdubError, match="window"):
        solve_windowed(T, S, window=1)
    with pytest.raises(VdubError, match="margin"):
        solve_windowed(T, S, window=10, margin=-1)


def test_back_pointers_exist_for_one_block_only():
    # exact DP keeps f x n int16 back-pointers (2.4 MB here); the windowed solver one block's (0.12 MB)
    T, S = _pair(9, 600, 2000, k=3)
    solve_windowed(T[:50], S[:60], window=20)   # compile / load the kernels outside the measurement
    tracemalloc.start()
    try:
        r = solve_windowed(T, S, window=100, margin=8)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    full = S.shape[0] * T.shape[0] * 2
    assert peak < 0.4 * full, (peak, full)
    assert r.gap < 0.02
