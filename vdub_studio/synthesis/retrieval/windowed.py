"""The windowed retrieval solver for long shots: exact blocks, stitched seams, a proven gap.

Exact dynamic programming (:func:`~vdub_studio.synthesis.retrieval.exact.solve_retrieval`)
keeps one back-pointer per synthesised frame and target frame: ``f x n`` int16, 450 MB for a
10-minute shot (``f = n = 15000``). The windowed solver cuts the shot into blocks of at most
``window`` frames and solves each exactly (the same pruned step, over *all* target frames),
so only one block's back-pointers exist at a time. The blocks' optima give a lower bound of
the global optimum, the stitched retrieval an upper bound, and their difference is the gap
reported (``docs/retrieval.md``, "Long shots").
"""

from __future__ import annotations

import math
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
from vdub_studio.synthesis.retrieval.exact import _backend, solve_retrieval

#: The windowed solver's block length, and the longest shot it solves exactly in one
#: block: one minute at 25 fps (back-pointers of 45 MB against 15,000 target frames).
WINDOW_FRAMES = 1500

#: Frames re-solved on each side of a seam between two blocks.
SEAM_MARGIN = 24


def _blocks(f: int, window: int) -> np.ndarray:
    """Block boundaries ``0 = b_0 < b_1 < ... = f``: the fewest equal blocks of at most ``window`` frames."""
    count = max(1, math.ceil(f / window))
    return np.round(np.linspace(0, f, count + 1)).astype(np.int64)


def solve_windowed(
    P_T,
    P_S,
    *,
    window: int = WINDOW_FRAMES,
    margin: int = SEAM_MARGIN,
    w_b: float = 1.0,
    w_m: float = 10.0,
    w_f: float = 1000.0,
    backend: str = "auto",
    progress: Progress | None = None,
) -> RetrievalResult:
    """Space-time retrieval of a long shot in exact blocks, with a proven optimality gap.

    1. The shot is cut into the fewest equal blocks of at most ``window`` frames.
       Each block is solved exactly with free ends (every target frame a candidate).
       The energy is a chain, so the global optimum's energy is the sum of its
       blocks' own terms plus the pair terms across the seams (non-negative): the
       sum ``L`` of the blocks' optima is a lower bound of it.
    2. The blocks' retrievals are joined, and the ``2 margin`` frames around each
       seam are re-solved exactly with their outer neighbours held fixed (as
       :func:`~vdub_studio.synthesis.retrieval.exact.resolve_window`), which never
       raises the energy.
    3. ``gap = (E - L) / E``: no retrieval is more than ``gap`` (relative) below ``E``.

    Only one block's back-pointers (``window x n``) exist at a time. With
    ``f <= window`` this is the exact solver (same indices, ``gap == 0``).

    Parameters
    ----------
    P_T : array_like, shape (n, k)
        Target features.
    P_S : array_like, shape (f, k)
        Synthesised features.
    window : int
        Block length in frames (at least 2).
    margin : int
        Frames re-solved on each side of a seam (clipped to fit inside the blocks).
    w_b, w_m, w_f : float
        Weights, as in :func:`~vdub_studio.synthesis.retrieval.exact.solve_retrieval`.
    backend : {"auto", "numba", "numpy"}
        The step kernel, as there.
    progress : Progress, optional
        Reports per frame and raises ``Cancelled`` when cancelled.

    Returns
    -------
    RetrievalResult
        ``method == "windowed"``, ``certificate == "lower-bound"``, ``lower_bound`` and
        ``gap``; with ``f <= window`` the exact solver's result.

    Raises
    ------
    VdubError
        On malformed features, weights, window or margin.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> T, S = rng.normal(size=(60, 3)) * 100, rng.normal(size=(90, 3)) * 100
    >>> r = solve_windowed(T, S, window=40, margin=5)
    >>> r.certificate, r.lower_bound <= solve_retrieval(T, S).energy <= r.energy
    ('lower-bound', True)
    """
    if int(window) < 2:
        raise VdubError(f"retrieval window must be at least 2 frames, got {window}.")
    if int(margin) < 0:
        raise VdubError(f"seam margin must be non-negative, got {margin}.")
    T, S = check_features(P_T, P_S)
    w = check_weights(w_b, w_m, w_f)
    f = S.shape[0]
    progress = progress or null_progress()
    if f <= window:
        return solve_retrieval(T, S, w_b=w[0], w_m=w[1], w_f=w[2], backend=backend, progress=progress)
    start = time.perf_counter()
    kind = _backend(backend)
    bounds = _blocks(f, int(window))
    margin = min(int(margin), int(np.diff(bounds).min()) // 2)
    idx = np.empty(f, dtype=np.int64)
    lower = 0.0
    solve = progress.sub(0.0, 0.95)
    for a, b in zip(bounds[:-1], bounds[1:]):
        step = _dp.get_step(kind, T)
        part, cost = _dp.viterbi(T, S, w, step, t0=int(a), t1=int(b), before=None, after=None,
                                 progress=solve.sub(a / f, b / f, "retrieving target frames"))
        idx[a:b] = part
        lower += cost
    seams = progress.sub(0.95, 1.0, "joining the blocks")
    for s, seam in enumerate(bounds[1:-1]):
        a, b = int(seam) - margin, int(seam) + margin
        if b > a:
            step = _dp.get_step(kind, T)
            idx[a:b], _ = _dp.viterbi(T, S, w, step, t0=a, t1=b, before=int(idx[a - 1]) if a > 0 else None,
                                      after=int(idx[b]) if b < f else None, progress=null_progress())
        seams.update(s + 1, len(bounds) - 2)
    result = make_result(T, S, idx, w, seconds=0.0, method="windowed", certificate="lower-bound", gap=0.0)
    # the blocks' optima are sums of the same terms, rounded differently: never claim E < L
    lower = min(lower, result.energy)
    gap = (result.energy - lower) / result.energy if result.energy > 0 else 0.0
    return make_result(T, S, idx, w, seconds=time.perf_counter() - start, method="windowed",
                       certificate="lower-bound", gap=gap, lower_bound=lower)

