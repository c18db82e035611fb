"""Exact solvers of the retrieval energy: pruned dynamic programming, its local re-solve, dense DP.

The paper (section 5.1) calls the exact shortest path too expensive and uses a
hyper-heuristic. The energy is a chain over ``t``, so Viterbi is exact; the
pruned step of :mod:`._dp` makes it fast enough to be the default.
"""

from __future__ import annotations

import time

import numpy as np

from vdub_studio.core.errors import VdubError
from vdub_studio.core.progress import Progress, null_progress
from vdub_studio.synthesis.retrieval import _dp
from vdub_studio.synthesis.retrieval.energy import (
    RetrievalResult,
    check_features,
    check_weights,
    make_result,
)


def _backend(backend: str) -> str:
    if backend == "auto":
        return "numba" if _dp.HAVE_NUMBA else "numpy"
    if backend not in ("numba", "numpy"):
        raise VdubError(f"unknown retrieval backend {backend!r}; use 'auto', 'numba' or 'numpy'.")
    if backend == "numba" and not _dp.HAVE_NUMBA:
        raise VdubError("retrieval backend 'numba' was requested but numba is not installed.")
    return backend


def solve_retrieval(
    P_T,
    P_S,
    *,
    w_b: float = 1.0,
    w_m: float = 10.0,
    w_f: float = 1000.0,
    backend: str = "auto",
    progress: Progress | None = None,
) -> RetrievalResult:
    """Globally optimal space-time retrieval (paper Eq. 4-8), by pruned dynamic programming.

    Parameters
    ----------
    P_T : array_like, shape (n, k)
        Mouth features of the target frames (the candidates), in the units of
        :func:`~vdub_studio.synthesis.retrieval.features.mouth_features`.
    P_S : array_like, shape (f, k)
        Mouth features of the synthesised frames, same basis and units.
    w_b, w_m, w_f : float
        Weights of the feature, motion and frame-distance terms (the paper's
        1, 10, 1000 by default).
    backend : {"auto", "numba", "numpy"}
        The pruned step compiled with numba (when installed), or the dense
        vectorised NumPy step (exact too, but O(f n^2)); "auto" prefers numba.
    progress : Progress, optional
        Reports per frame and raises ``Cancelled`` when cancelled.

    Returns
    -------
    RetrievalResult
        ``certificate == "global-optimum"``, ``gap == 0``: no retrieval has a
        lower energy (ties between equal-energy retrievals are broken arbitrarily).

    Raises
    ------
    VdubError
        On malformed features or weights.

    Examples
    --------
    >>> T = np.array([[0.0], [50.0], [100.0]])
    >>> r = solve_retrieval(T, np.array([[100.0], [100.0], [0.0]]))
    >>> r.indices.tolist()
    [2, 2, 0]
    """
    T, S = check_features(P_T, P_S)
    w = check_weights(w_b, w_m, w_f)
    start = time.perf_counter()
    step = _dp.get_step(_backend(backend), T)
    idx, _ = _dp.viterbi(T, S, w, step, t0=0, t1=S.shape[0], before=None, after=None,
                         progress=progress or null_progress())
    return make_result(T, S, idx, w, seconds=time.perf_counter() - start, method="exact",
                       certificate="global-optimum", gap=0.0)


def warm_up() -> float:
    """Load the compiled retrieval kernels now; returns the seconds it took.

    The first call of the numba kernels loads them from numba's cache and sets
    up its type registry, about 0.3 s in which the calling thread holds the
    GIL. An interactive application calls this before its event loop starts,
    so the first edit's local re-solve does not freeze the window. Later
    calls cost about a millisecond.

    Examples
    --------
    >>> warm_up() >= 0.0
    True
    """
    start = time.perf_counter()
    rng = np.random.default_rng(0)
    T, S = rng.random((40, 3)) * 100.0, rng.random((12, 3)) * 100.0
    r = solve_retrieval(T, S)
    # numba compiles one specialisation per argument layout, and the pipeline's
    # features are read-only arrays: load that one too (with the local re-solve)
    T.setflags(write=False)
    S.setflags(write=False)
    resolve_window(T, S, r, 4, 8, margin=2)
    return time.perf_counter() - start


def solve_dense(
    P_T,
    P_S,
    *,
    w_b: float = 1.0,
    w_m: float = 10.0,
    w_f: float = 1000.0,
    progress: Progress | None = None,
) -> RetrievalResult:
    """Brute-force dense dynamic programming: every one of the ``n^2`` transitions per frame.

    The reference for :func:`solve_retrieval` and the speed baseline. Memory is
    a few ``n x n`` float64 arrays; time grows as ``f n^2`` (use it for
    ``n <= ~1000``).

    Parameters and Returns are as for :func:`solve_retrieval` (``method == "dense"``).

    Examples
    --------
    >>> T = np.array([[0.0], [50.0], [100.0]])
    >>> solve_dense(T, np.array([[100.0], [100.0], [0.0]])).indices.tolist()
    [2, 2, 0]
    """
    T, S = check_features(P_T, P_S)
    w = check_weights(w_b, w_m, w_f)
    start = time.perf_counter()
    step = _dp.DenseStep(T, _dp.phi_table(T.shape[0]))
    idx, _ = _dp.viterbi(T, S, w, step, t0=0, t1=S.shape[0], before=None, after=None,
                         progress=progress or null_progress())
    return make_result(T, S, idx, w, seconds=time.perf_counter() - start, method="dense",
                       certificate="global-optimum", gap=0.0)


def resolve_window(
    P_T,
    P_S,
    previous: RetrievalResult,
    t0: int,
    t1: int,
    *,
    margin: int = 12,
    w_b: float | None = None,
    w_m: float | None = None,
    w_f: float | None = None,
    backend: str = "auto",
    dense: bool = False,
    progress: Progress | None = None,
) -> RetrievalResult:
    """Re-solve the retrieval around an edit of ``P_S[t0:t1]``, keeping the rest.

    The frames ``[a, b) = [t0 - margin, t1 + margin)`` (clipped to the shot) are
    solved exactly with the indices of ``previous`` at ``a - 1`` and ``b`` held
    fixed; outside the window ``previous.indices`` is kept. The result is optimal
    among all retrievals that agree with ``previous`` outside ``[a, b)``.

    Parameters
    ----------
    P_T : array_like, shape (n, k)
        Target features (unchanged since ``previous``).
    P_S : array_like, shape (f, k)
        Synthesised features after the edit.
    previous : RetrievalResult
        The retrieval before the edit, over the same ``f`` frames.
    t0, t1 : int
        The edited frames ``[t0, t1)``.
    margin : int
        Extra frames re-solved on each side.
    w_b, w_m, w_f : float, optional
        Weights; by default those of ``previous``.
    backend : {"auto", "numba", "numpy"}
        As in :func:`solve_retrieval`.
    dense : bool
        Use the dense step instead (reference; slow for large ``n``).
    progress : Progress, optional

    Returns
    -------
    RetrievalResult
        ``method == "window"``, ``certificate == "window-optimum"``,
        ``window == (a, b)``; energy and terms over the whole shot.

    Raises
    ------
    VdubError
        If the frame range or ``previous`` does not fit ``P_S``.
    """
    T, S = check_features(P_T, P_S)
    f = S.shape[0]
    if previous.n_frames != f:
        raise VdubError(f"the previous retrieval covers {previous.n_frames} frames, the features {f}.")
    if previous.indices.max() >= T.shape[0]:
        raise VdubError("the previous retrieval refers to target frames beyond the target features.")
    if not (0 <= t0 < t1 <= f):
        raise VdubError(f"edited frame range [{t0}, {t1}) is not inside [0, {f}).")
    if margin < 0:
        raise VdubError(f"re-solve margin must be non-negative, got {margin}.")
    pw = previous.weights
    w = check_weights(pw[0] if w_b is None else w_b, pw[1] if w_m is None else w_m,
                      pw[2] if w_f is None else w_f)
    start = time.perf_counter()
    a, b = max(0, t0 - margin), min(f, t1 + margin)
    before = int(previous.indices[a - 1]) if a > 0 else None
    after = int(previous.indices[b]) if b < f else None
    if dense:
        step = _dp.DenseStep(T, _dp.phi_table(T.shape[0]))
    else:
        step = _dp.get_step(_backend(backend), T)
    win, _ = _dp.viterbi(T, S, w, step, t0=a, t1=b, before=before, after=after,
                         progress=progress or null_progress())
    idx = previous.indices.copy()
    idx[a:b] = win
    return make_result(T, S, idx, w, seconds=time.perf_counter() - start, method="window",
                       certificate="window-optimum", gap=0.0, window=(a, b))
