"""The paper's solver (section 5.1.5): a hyper-heuristic over four local operators.

Starting from the closest target frame per synthesised frame, each iteration picks
one of four operators, applies it to a random place and keeps the change when it
lowers the energy. The operator is chosen by a reinforcement-learning rule: a
softmax over each operator's running mean reward (energy decrease per call),
mixed with an epsilon of uniform exploration. The reward is the energy decrease
per unit of (deterministically estimated) work, so a costly operator must earn more. This is the baseline the exact
solver is measured against; it certifies nothing.

Operators
---------
``change``
    set one ``i(t)`` to another candidate: one of the target frames closest to
    ``P_S[t]``, or a continuation of a neighbour (``i(t-1)``, ``i(t-1) + 1``, ...).
``shift``
    add the same offset to the indices of a short segment.
``copy``
    overwrite a short segment with the run continuing the left (or right)
    neighbour, played on or held.
``window``
    re-optimise a short window exactly over a small candidate set (the closest
    frames and the current and neighbouring indices), with its ends fixed.
"""

from __future__ import annotations

import time

import numpy as np

from vdub_studio.core.errors import VdubError
from vdub_studio.core.progress import Progress, null_progress
from vdub_studio.synthesis.retrieval.energy import (
    RetrievalResult,
    check_features,
    check_weights,
    make_result,
)

OPERATORS = ("change", "shift", "copy", "window")


class _Energy:
    """Local energy of index segments (unaries and the pair terms touching them)."""

    def __init__(self, T, S, w):
        self.T, self.S = T, S
        self.w_b, self.w_m, self.w_f = w
        self.f = S.shape[0]

    def local(self, idx: np.ndarray, a: int, b: int, seg: np.ndarray) -> float:
        """Energy terms that involve frames ``[a, b)`` if they held ``seg``."""
        lo, hi = max(a - 1, 0), min(b + 1, self.f)
        full = idx[lo:hi].copy()
        full[a - lo: a - lo + (b - a)] = seg
        R = self.T[full]
        S = self.S[lo:hi]
        e = self.w_b * float(np.linalg.norm(R[a - lo: a - lo + (b - a)] - S[a - lo: a - lo + (b - a)], axis=1).sum())
        if hi - lo > 1:
            e += self.w_m * float(np.linalg.norm((R[:-1] - R[1:]) - (S[:-1] - S[1:]), axis=1).sum())
            e += self.w_f * float((-np.expm1(-np.abs(np.diff(full)).astype(np.float64))).sum())
        return e


def _closest(T: np.ndarray, S: np.ndarray, m: int) -> np.ndarray:
    """The ``m`` target frames closest to each synthesised frame, (f, m), nearest first."""
    m = min(m, T.shape[0])
    out = np.empty((S.shape[0], m), dtype=np.int64)
    for a in range(0, S.shape[0], 256):
        d = np.linalg.norm(S[a: a + 256, None, :] - T[None, :, :], axis=2)
        part = np.argpartition(d, m - 1, axis=1)[:, :m] if m < T.shape[0] else np.tile(np.arange(T.shape[0]), (d.shape[0], 1))
        order = np.argsort(np.take_along_axis(d, part, axis=1), axis=1)
        out[a: a + 256] = np.take_along_axis(part, order, axis=1)
    return out


def _window_dp(E: _Energy, idx: np.ndarray, a: int, b: int, cands: np.ndarray) -> np.ndarray:
    """Exact DP over ``cands`` for frames ``[a, b)`` with ``idx[a-1]``, ``idx[b]`` fixed."""
    T, S = E.T, E.S
    Tc = T[cands]
    L = b - a
    cost = E.w_b * np.linalg.norm(Tc - S[a], axis=1)
    if a > 0:
        p = idx[a - 1]
        cost = cost + E.w_m * np.linalg.norm((T[p] - Tc) - (S[a - 1] - S[a]), axis=1) \
            + E.w_f * -np.expm1(-np.abs(p - cands).astype(np.float64))
    F = E.w_f * -np.expm1(-np.abs(cands[:, None] - cands[None, :]).astype(np.float64))
    dT = Tc[:, None, :] - Tc[None, :, :]
    bp = np.zeros((L, len(cands)), dtype=np.int64)
    for s in range(1, L):
        t = a + s
        X = dT - (S[t - 1] - S[t])
        V = cost[:, None] + E.w_m * np.sqrt(np.einsum("abk,abk->ab", X, X)) + F
        bp[s] = np.argmin(V, axis=0)
        cost = V[bp[s], np.arange(len(cands))] + E.w_b * np.linalg.norm(Tc - S[t], axis=1)
    if b < E.f:
        nx = idx[b]
        cost = cost + E.w_m * np.linalg.norm((Tc - T[nx]) - (S[b - 1] - S[b]), axis=1) \
            + E.w_f * -np.expm1(-np.abs(cands - nx).astype(np.float64))
    j = int(np.argmin(cost))
    out = np.empty(L, dtype=np.int64)
    for s in range(L - 1, -1, -1):
        out[s] = cands[j]
        j = bp[s, j]
    return out


def solve_hyperheuristic(
    P_T,
    P_S,
    *,
    w_b: float = 1.0,
    w_m: float = 10.0,
    w_f: float = 1000.0,
    iterations: int | None = None,
    seed: int = 0,
    epsilon: float = 0.1,
    temperature: float = 0.5,
    progress: Progress | None = None,
) -> RetrievalResult:
    """Approximate retrieval with the paper's adaptive local search.

    Parameters
    ----------
    P_T : array_like, shape (n, k)
        Target features.
    P_S : array_like, shape (f, k)
        Synthesised features.
    w_b, w_m, w_f : float
        Weights (the paper's by default).
    iterations : int, optional
        Operator applications; default ``20 * f``.
    seed : int
        Seed of the random choices (the result is deterministic given it).
    epsilon : float
        Probability of picking an operator uniformly at random.
    temperature : float
        Softmax temperature on the operators' normalised mean rewards (decrease per work unit).
    progress : Progress, optional

    Returns
    -------
    RetrievalResult
        ``method == "hyperheuristic"``, ``certificate == "none"``, ``gap`` NaN.

    Examples
    --------
    >>> T = np.array([[0.0], [50.0], [100.0]])
    >>> r = solve_hyperheuristic(T, np.array([[100.0], [100.0], [0.0]]), iterations=50)
    >>> r.indices.tolist()
    [2, 2, 0]
    """
    T, S = check_features(P_T, P_S)
    w = check_weights(w_b, w_m, w_f)
    f, n = S.shape[0], T.shape[0]
    iters = 20 * f if iterations is None else int(iterations)
    if iters < 0:
        raise VdubError(f"hyper-heuristic iterations must be non-negative, got {iters}.")
    if not (0.0 <= epsilon <= 1.0) or temperature <= 0:
        raise VdubError("hyper-heuristic epsilon must lie in [0, 1] and temperature be positive.")
    progress = progress or null_progress()
    start = time.perf_counter()
    rng = np.random.default_rng(seed)
    E = _Energy(T, S, w)
    near = _closest(T, S, 8)
    idx = near[:, 0].copy()
    reward = np.ones(len(OPERATORS))
    calls = np.ones(len(OPERATORS))
    every = max(1, iters // 50)
    for it in range(iters):
        mean = reward / calls
        if rng.random() < epsilon:
            op = int(rng.integers(len(OPERATORS)))
        else:
            z = mean / (mean.max() + 1e-12) / temperature
            p = np.exp(z - z.max())
            op = int(rng.choice(len(OPERATORS), p=p / p.sum()))
        a, b, seg, work = _propose(op, idx, near, rng, E, n, f)
        gain = 0.0
        if seg is not None:
            old = E.local(idx, a, b, idx[a:b])
            new = E.local(idx, a, b, seg)
            if new < old - 1e-9 * max(1.0, abs(old)):
                idx[a:b] = seg
                gain = old - new
        # reward: energy decrease per unit of work (a costly operator must earn more);
        # running means with a slow decay so the choice adapts over the run
        reward[op] = 0.98 * reward[op] + gain
        calls[op] = 0.98 * calls[op] + work
        if it % every == 0:
            progress.update(it, iters, "retrieval: hyper-heuristic")
    progress.update(1.0, None)
    return make_result(T, S, idx, w, seconds=time.perf_counter() - start, method="hyperheuristic",
                       certificate="none", gap=float("nan"))


def _propose(op: int, idx, near, rng, E: _Energy, n: int, f: int):
    """One move of operator ``op``: ``(a, b, new_segment, work)`` (segment None: no move).

    ``work`` is a deterministic cost in units of about one local energy evaluation
    (the window operator's DP costs about ``L * candidates / 8`` of those).
    """
    if op == 0:  # change one index
        t = int(rng.integers(f))
        opts = list(near[t])
        for nb, step in ((t - 1, 1), (t + 1, -1)):
            if 0 <= nb < f:
                opts += [idx[nb], idx[nb] + step]
        c = int(opts[int(rng.integers(len(opts)))])
        if not 0 <= c < n or c == idx[t]:
            return t, t + 1, None, 1.0
        return t, t + 1, np.array([c]), 1.0
    L = int(rng.integers(2, 17))
    a = int(rng.integers(0, max(1, f - L + 1)))
    b = min(f, a + L)
    if op == 1:  # shift a segment
        delta = int(rng.choice((-3, -2, -1, 1, 2, 3)))
        seg = idx[a:b] + delta
        if seg.min() < 0 or seg.max() >= n:
            return a, b, None, 1.0
        return a, b, seg, 1.0
    if op == 2:  # copy a neighbour's run (played on or held)
        rate = int(rng.integers(0, 2))
        if (rng.random() < 0.5 and a > 0) or b >= f:
            if a == 0:
                return a, b, None, 1.0
            seg = idx[a - 1] + rate * np.arange(1, b - a + 1)
        else:
            seg = idx[b] - rate * np.arange(b - a, 0, -1)
        if seg.min() < 0 or seg.max() >= n:
            return a, b, None, 1.0
        return a, b, seg, 1.0
    # re-optimise a short window
    b = min(f, a + min(L, 8))
    pool = [near[a:b, :4].ravel(), idx[a:b]]
    if a > 0:
        pool.append(idx[a - 1] + np.arange(0, b - a + 1))
    if b < f:
        pool.append(idx[b] - np.arange(0, b - a + 1))
    cands = np.unique(np.concatenate(pool))
    cands = cands[(cands >= 0) & (cands < n)]
    return a, b, _window_dp(E, idx, a, b, cands), max(1.0, (b - a) * len(cands) / 8.0)
