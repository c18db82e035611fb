"""Exact retrieval solvers against brute force, on small synthetic instances."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from vdub_studio.core.errors import Cancelled, VdubError
from vdub_studio.core.progress import Progress
from vdub_studio.synthesis.retrieval import (
    energy_terms,
    resolve_window,
    retrieval_energy,
    solve_dense,
    solve_hyperheuristic,
    solve_retrieval,
)
from vdub_studio.synthesis.retrieval import _dp

from walks import BACKENDS, _walk


def _instance(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 40))
    f = int(rng.integers(1, 40))
    k = int(rng.integers(1, 6))
    scale = float(rng.choice([1.0, 30.0, 100.0, 400.0]))
    T = _walk(rng, n, k, scale)
    S = _walk(rng, f, k, scale)
    kind = seed % 5
    if kind == 1 and n > 3:  # duplicate target frames
        T[rng.integers(n, size=n // 2)] = T[rng.integers(n)]
    elif kind == 2:  # no synthesised motion at all
        S[:] = S[0]
    elif kind == 3:  # every target frame identical
        T[:] = T[0]
    elif kind == 4:  # synthesised frames copied from the target (a perfect retrieval exists)
        S = T[rng.integers(n, size=f)] + rng.normal(size=(f, k)) * 0.01
    w = [(1.0, 10.0, 1000.0), (1.0, 0.0, 1000.0), (1.0, 10.0, 0.0), (0.0, 10.0, 1000.0),
         (2.5, 3.0, 50.0)][seed % 5 if seed % 3 else 0]
    return T, S, dict(w_b=w[0], w_m=w[1], w_f=w[2])


def _brute(T, S, w_b, w_m, w_f):
    best = np.inf
    for idx in itertools.product(range(T.shape[0]), repeat=S.shape[0]):
        best = min(best, retrieval_energy(T, S, np.array(idx), w_b=w_b, w_m=w_m, w_f=w_f))
    return best


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("seed", range(60))
def test_exact_equals_dense_dp(seed, backend):
    T, S, w = _instance(seed)
    exact = solve_retrieval(T, S, backend=backend, **w)
    dense = solve_dense(T, S, **w)
    assert exact.energy == pytest.approx(dense.energy, rel=1e-6, abs=1e-9)
    assert exact.certificate == "global-optimum" and exact.gap == 0.0


@pytest.mark.parametrize("backend", BACKENDS)
def test_exact_equals_dense_on_larger_instance(backend):
    rng = np.random.default_rng(7)
    T = _walk(rng, 300, 9, 40.0)
    S = _walk(rng, 120, 9, 40.0)
    exact = solve_retrieval(T, S, backend=backend)
    dense = solve_dense(T, S)
    assert exact.energy == pytest.approx(dense.energy, rel=1e-9)
    # a real mix of holds, steps and cuts, not a degenerate freeze
    assert 0.0 < exact.repeat_fraction < 1.0


@pytest.mark.parametrize("seed", range(8))
def test_exact_equals_enumeration(seed):
    rng = np.random.default_rng(100 + seed)
    n, f, k = int(rng.integers(2, 6)), int(rng.integers(1, 5)), 2
    T = rng.normal(size=(n, k)) * 50
    S = rng.normal(size=(f, k)) * 50
    w = dict(w_b=1.0, w_m=float(rng.choice([0.5, 10.0])), w_f=float(rng.choice([10.0, 1000.0])))
    assert solve_retrieval(T, S, **w).energy == pytest.approx(_brute(T, S, **w), rel=1e-9)
    assert solve_dense(T, S, **w).energy == pytest.approx(_brute(T, S, **w), rel=1e-9)


@pytest.mark.parametrize("seed", range(10))
def test_reported_energy_matches_indices(seed):
    T, S, w = _instance(seed)
    r = solve_retrieval(T, S, **w)
    assert r.energy == pytest.approx(retrieval_energy(T, S, r.indices, **w), rel=1e-12, abs=1e-12)
    d_b, d_m, d_f = energy_terms(T, S, r.indices, **w)
    np.testing.assert_allclose(r.d_b, d_b)
    np.testing.assert_allclose(r.d_m, d_m)
    np.testing.assert_allclose(r.d_f, d_f)
    assert r.d_m[0] == 0.0 and r.d_f[0] == 0.0
    assert r.energy == pytest.approx(r.d_b.sum() + r.d_m.sum() + r.d_f.sum())
    assert r.indices.shape == (S.shape[0],) and r.indices.min() >= 0 and r.indices.max() < T.shape[0]


def test_energy_by_hand():
    T = np.array([[0.0, 0.0], [3.0, 4.0], [6.0, 8.0]])
    S = np.array([[0.0, 0.0], [6.0, 0.0]])
    d_b, d_m, d_f = energy_terms(T, S, [0, 2], w_b=1.0, w_m=10.0, w_f=1000.0)
    assert d_b.tolist() == [0.0, 8.0]  # |(6, 8) - (6, 0)|
    # (T0 - T2) - (S0 - S1) = (-6, -8) - (-6, 0) = (0, -8)
    assert d_m.tolist() == [0.0, pytest.approx(80.0)]
    assert d_f.tolist() == [0.0, pytest.approx(1000.0 * (1.0 - np.exp(-2.0)))]


@pytest.mark.parametrize("seed", range(6))
def test_heuristic_never_beats_exact(seed):
    rng = np.random.default_rng(200 + seed)
    T = _walk(rng, 80, 4, 40.0)
    S = _walk(rng, 60, 4, 40.0)
    exact = solve_retrieval(T, S)
    heur = solve_hyperheuristic(T, S, iterations=1500, seed=seed)
    assert heur.energy >= exact.energy * (1 - 1e-12)
    assert heur.energy == pytest.approx(retrieval_energy(T, S, heur.indices))
    assert heur.certificate == "none" and np.isnan(heur.gap)


def test_heuristic_improves_on_its_start_and_is_deterministic():
    rng = np.random.default_rng(3)
    T = _walk(rng, 60, 3, 40.0)
    S = _walk(rng, 50, 3, 40.0)
    start = np.argmin(np.linalg.norm(S[:, None] - T[None], axis=2), axis=1)
    a = solve_hyperheuristic(T, S, iterations=800, seed=5)
    b = solve_hyperheuristic(T, S, iterations=800, seed=5)
    assert a.energy < retrieval_energy(T, S, start)
    np.testing.assert_array_equal(a.indices, b.indices)


def _dense_window_reference(T, S, before, after, a, b, w_b, w_m, w_f):
    """Dense DP written out independently: frames [a, b) with fixed neighbours."""
    n = T.shape[0]
    phi = lambda d: 1.0 - np.exp(-np.abs(d))  # noqa: E731
    ii = np.arange(n)
    C = w_b * np.linalg.norm(T - S[a], axis=1)
    if before is not None:
        C = C + w_m * np.linalg.norm((T[before] - T) - (S[a - 1] - S[a]), axis=1) + w_f * phi(before - ii)
    for t in range(a + 1, b):
        V = C[:, None] + w_m * np.linalg.norm((T[:, None] - T[None]) - (S[t - 1] - S[t]), axis=2) \
            + w_f * phi(ii[:, None] - ii[None, :])
        C = V.min(axis=0) + w_b * np.linalg.norm(T - S[t], axis=1)
    if after is not None:
        C = C + w_m * np.linalg.norm((T - T[after]) - (S[b - 1] - S[b]), axis=1) + w_f * phi(ii - after)
    return C.min()


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("seed", range(12))
def test_local_resolve_is_window_optimal(seed, backend):
    rng = np.random.default_rng(300 + seed)
    n, f, k = 50, 60, 3
    T = _walk(rng, n, k, 40.0)
    S = _walk(rng, f, k, 40.0)
    w = dict(w_b=1.0, w_m=10.0, w_f=1000.0)
    prev = solve_retrieval(T, S, **w)
    t0 = int(rng.integers(0, f - 5))
    t1 = t0 + int(rng.integers(1, 6))
    S2 = S.copy()
    S2[t0:t1] += rng.normal(size=(t1 - t0, k)) * 80
    margin = int(rng.integers(0, 8))
    r = resolve_window(T, S2, prev, t0, t1, margin=margin, backend=backend)
    a, b = r.window
    assert (a, b) == (max(0, t0 - margin), min(f, t1 + margin))
    np.testing.assert_array_equal(r.indices[:a], prev.indices[:a])
    np.testing.assert_array_equal(r.indices[b:], prev.indices[b:])
    before = int(prev.indices[a - 1]) if a > 0 else None
    after = int(prev.indices[b]) if b < f else None
    ref = _dense_window_reference(T, S2, before, after, a, b, **w)
    # the window's own terms: everything but what lies wholly outside [a - 1, b]
    d_b, d_m, d_f = energy_terms(T, S2, r.indices, **w)
    own = d_b[a:b].sum() + d_m[a:min(b + 1, f)].sum() + d_f[a:min(b + 1, f)].sum()
    if a == 0:
        own -= d_m[0] + d_f[0]
    assert own == pytest.approx(ref, rel=1e-9)
    assert r.energy == pytest.approx(retrieval_energy(T, S2, r.indices, **w))
    # never worse than keeping the old indices on the edited features
    assert r.energy <= retrieval_energy(T, S2, prev.indices, **w) * (1 + 1e-12)
    dense = resolve_window(T, S2, prev, t0, t1, margin=margin, dense=True)
    assert dense.energy == pytest.approx(r.energy, rel=1e-9)


def test_local_resolve_of_whole_shot_is_global_optimum():
    rng = np.random.default_rng(11)
    T = _walk(rng, 40, 3, 40.0)
    S = _walk(rng, 30, 3, 40.0)
    prev = solve_hyperheuristic(T, S, iterations=10)
    r = resolve_window(T, S, prev, 0, 30)
    assert r.energy == pytest.approx(solve_dense(T, S).energy, rel=1e-9)


def test_invalid_inputs_raise_clear_errors():
    T = np.zeros((5, 2))
    with pytest.raises(VdubError, match="components"):
        solve_retrieval(T, np.zeros((3, 3)))
    with pytest.raises(VdubError, match="NaN"):
        solve_retrieval(T, np.full((3, 2), np.nan))
    with pytest.raises(VdubError, match="w_m"):
        solve_retrieval(T, np.zeros((3, 2)), w_m=-1.0)
    with pytest.raises(VdubError, match="backend"):
        solve_retrieval(T, np.zeros((3, 2)), backend="gpu")
    prev = solve_retrieval(T, np.zeros((3, 2)))
    with pytest.raises(VdubError, match="frame range"):
        resolve_window(T, np.zeros((3, 2)), prev, 2, 5)
    with pytest.raises(VdubError, match="covers 3 frames"):
        resolve_window(T, np.zeros((4, 2)), prev, 0, 1)


def test_inputs_are_not_modified_and_result_is_read_only():
    rng = np.random.default_rng(0)
    T = _walk(rng, 20, 2, 30.0)
    S = _walk(rng, 15, 2, 30.0)
    T0, S0 = T.copy(), S.copy()
    r = solve_retrieval(T, S)
    np.testing.assert_array_equal(T, T0)
    np.testing.assert_array_equal(S, S0)
    with pytest.raises(ValueError):
        r.indices[0] = 1


def test_cancel_stops_the_solver():
    rng = np.random.default_rng(0)
    T = _walk(rng, 30, 2, 30.0)
    S = _walk(rng, 200, 2, 30.0)
    p = Progress()
    p.cancel()
    with pytest.raises(Cancelled):
        solve_retrieval(T, S, progress=p)
    seen = []
    solve_retrieval(T, S, progress=Progress(lambda frac, msg: seen.append(frac)))
    assert seen and seen[-1] == 1.0 and seen == sorted(seen)


@pytest.mark.skipif(not _dp.HAVE_NUMBA, reason="the threaded step is the compiled one")
def test_threaded_step_is_exact_and_leaves_no_thread(monkeypatch):
    import threading

    monkeypatch.setattr(_dp, "THREADS", 2)
    rng = np.random.default_rng(21)
    T = _walk(rng, 700, 6, 40.0)
    S = _walk(rng, 25, 6, 40.0)
    before = set(threading.enumerate())
    exact = solve_retrieval(T, S)
    assert [t for t in threading.enumerate() if t not in before and t.is_alive()] == []
    assert exact.energy == pytest.approx(solve_dense(T, S).energy, rel=1e-9)
