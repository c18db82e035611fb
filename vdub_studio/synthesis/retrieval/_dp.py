"""Dynamic programming over synthesised frames: the shared driver and its step kernels.

The energy is a chain, so Viterbi over ``t`` is exact. With
``C_t(j)`` the cheapest energy of frames ``0..t`` ending in target frame ``j``::

    C_t(j) = w_b ||T_j - S_t|| + min_i  C_{t-1}(i) + w_m ||T_i - q_j|| + w_f phi(|i - j|)

where ``q_j = T_j + (S_{t-1} - S_t)`` and ``phi(d) = 1 - exp(-d)``. A *step kernel*
computes the inner minimum (and its argmin) for every ``j``.

Pruned steps, exact (``docs/retrieval.md`` has the full argument):

* *Near band* ``|i - j| < K``: evaluated exactly (``2K - 1`` candidates).
* *Far* ``|i - j| >= K``: the frame term lies in ``[w_f phi(K), w_f)``, so a far
  candidate costs at least ``C(i) + w_m ||T_i - q_j|| + w_f phi(K)``.
* :class:`TreeStep` (compiled): branch and bound over a static ball tree of the
  target features with per-node ``min C`` and ``min(C(i) - w_m ||T_i - centre||)``
  (a cone bound), queries in tree order, warm-started from recent winners.
* :class:`DenseStep`: all ``n^2`` transitions (reference, baseline, and the
  fallback without numba: pruning without compiled loops lost to it on real data).

No bound drops a candidate that could be strictly better, so the result equals
dense dynamic programming (up to ties).
"""

from __future__ import annotations

import hashlib
import os
from collections import OrderedDict

import numpy as np

from vdub_studio.core.progress import Progress

try:  # numba compiles the pruned step; without it the dense NumPy step runs.
    if os.environ.get("VDUB_NO_NUMBA"):
        raise ImportError("numba disabled by VDUB_NO_NUMBA")
    import numba as _numba
except ImportError:  # pragma: no cover - exercised only without numba
    _numba = None

HAVE_NUMBA = _numba is not None

#: Half-width of the exactly evaluated near band; 1 - exp(-7) is within 1e-3 of 1.
NEAR_BAND = 7

_PAIRWISE_CACHE: OrderedDict[bytes, np.ndarray] = OrderedDict()


def phi_table(n: int) -> np.ndarray:
    """``phi(d) = 1 - exp(-d)`` for ``d = 0..n``."""
    return -np.expm1(-np.arange(n + 1, dtype=np.float64))


def pairwise_distances(T: np.ndarray) -> np.ndarray:
    """Euclidean distances between all rows of ``T`` (n, n), cached by content.

    Computed coordinate by coordinate (no ``|a|^2 + |b|^2 - 2ab`` cancellation),
    so they are exact to rounding. The returned array is read-only.
    """
    key = hashlib.blake2b(T.tobytes(), digest_size=16, person=str(T.shape).encode()[:16]).digest()
    hit = _PAIRWISE_CACHE.get(key)
    if hit is not None:
        _PAIRWISE_CACHE.move_to_end(key)
        return hit
    n = T.shape[0]
    sq = np.zeros((n, n))
    for c in range(T.shape[1]):
        diff = T[:, c, None] - T[None, :, c]
        diff *= diff
        sq += diff
    np.sqrt(sq, out=sq)
    sq.setflags(write=False)
    _PAIRWISE_CACHE[key] = sq
    while len(_PAIRWISE_CACHE) > 2:
        _PAIRWISE_CACHE.popitem(last=False)
    return sq


def transition_from(T, i0: int, D, w_m: float, w_f: float, phi) -> np.ndarray:
    """Cost of the transition from the fixed target frame ``i0`` to every ``j``."""
    n = T.shape[0]
    return w_m * np.linalg.norm(T[i0] - T - D, axis=1) + w_f * phi[np.abs(np.arange(n) - i0)]


def transition_to(T, j0: int, D, w_m: float, w_f: float, phi) -> np.ndarray:
    """Cost of the transition from every ``i`` to the fixed target frame ``j0``."""
    n = T.shape[0]
    return w_m * np.linalg.norm(T - T[j0] - D, axis=1) + w_f * phi[np.abs(np.arange(n) - j0)]


# --------------------------------------------------------------------------- step kernels
class BallTree:
    """A static ball tree over the target features (nodes in pre-order, arrays only).

    Node ``v`` covers ``perm[start[v]:end[v]]``; every point of it lies within
    ``radius[v]`` of ``centre[v]``, point ``perm[start[v] + r]`` at distance
    ``pdist[poff[v] + r]``; ``left[v] == -1`` marks a leaf.
    """

    LEAF = 16

    def __init__(self, T: np.ndarray):
        n, k = T.shape
        perm = np.arange(n, dtype=np.int64)
        start, end, left, right, centre = [], [], [], [], []

        def build(lo: int, hi: int) -> int:
            v = len(start)
            pts = T[perm[lo:hi]]
            start.append(lo)
            end.append(hi)
            centre.append(pts.mean(axis=0))
            left.append(-1)
            right.append(-1)
            if hi - lo > self.LEAF:
                axis = int(np.argmax(pts.max(axis=0) - pts.min(axis=0)))
                sub = np.argsort(pts[:, axis], kind="stable")
                perm[lo:hi] = perm[lo:hi][sub]
                mid = (lo + hi) // 2
                left[v] = build(lo, mid)
                right[v] = build(mid, hi)
            return v

        build(0, n)
        self.perm = perm
        self.Tp = np.ascontiguousarray(T[perm])
        self.start = np.array(start, dtype=np.int64)
        self.end = np.array(end, dtype=np.int64)
        self.left = np.array(left, dtype=np.int64)
        self.right = np.array(right, dtype=np.int64)
        self.centre = np.ascontiguousarray(centre, dtype=np.float64)
        V = len(start)
        sizes = self.end - self.start
        self.poff = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
        self.pdist = np.empty(int(sizes.sum()))
        for v in range(V):
            idx = perm[self.start[v]: self.end[v]]
            o = self.poff[v]
            self.pdist[o: o + len(idx)] = np.sqrt(np.sum((T[idx] - self.centre[v]) ** 2, axis=1))
        # widen by rounding slack so that the triangle bounds stay true bounds
        tol = 1e-9 * (1.0 + float(np.abs(T).max(initial=0.0)))
        self.radius = np.array([self.pdist[o: o + m].max() for o, m in zip(self.poff, sizes)]) + tol
        self.tol = tol


_TREE_CACHE: OrderedDict[bytes, BallTree] = OrderedDict()


def cached_tree(T: np.ndarray) -> BallTree:
    """:class:`BallTree` of ``T``, cached by content."""
    key = hashlib.blake2b(T.tobytes(), digest_size=16, person=str(T.shape).encode()[:16]).digest()
    hit = _TREE_CACHE.get(key)
    if hit is None:
        hit = BallTree(T)
        _TREE_CACHE[key] = hit
        while len(_TREE_CACHE) > 2:
            _TREE_CACHE.popitem(last=False)
    else:
        _TREE_CACHE.move_to_end(key)
    return hit


#: numba fast-math flags: reassociation and fused multiply-add change only the rounding
#: of the short sums (far below the 1e-9 slack of the bounds); no NaN / Inf assumptions.
_FASTMATH = {"reassoc", "contract", "arcp"}

if HAVE_NUMBA:

    @_numba.njit(cache=True, nogil=True, fastmath=_FASTMATH)
    def _node_bounds(C, w_m, perm, start, end, poff, pdist, tol, nmin, g):  # pragma: no cover
        """Per node: min C, and min of C(i) - w_m ||T_i - centre|| (minus slack)."""
        for v in range(start.shape[0]):
            m = np.inf
            gg = np.inf
            for r in range(start[v], end[v]):
                c = C[perm[r]]
                if c < m:
                    m = c
                x = c - w_m * (pdist[poff[v] + r - start[v]] + tol)
                if x < gg:
                    gg = x
            nmin[v] = m
            g[v] = gg

    @_numba.njit(cache=True, nogil=True, fastmath=_FASTMATH)
    def _step_tree_impl(T, Tp, D, C, Cp, phi, w_m, w_f, K, perm, start, end, left, right, centre,
                        radius, poff, pdist, nmin, g, tol, chunk, stride, phase,
                        out_best, out_arg):  # pragma: no cover
        """Inner minimum for the queries ``j = perm[jj]`` of this call's chunks (see below).

        ``Tp`` and ``Cp`` are ``T`` and ``C`` in tree order.
        """
        n, k = T.shape
        V = start.shape[0]
        thr = w_f * phi[K]
        stack = np.empty(2 * V + 2, dtype=np.int64)
        sbound = np.empty(2 * V + 2)
        sdist = np.empty(2 * V + 2)
        q = np.empty(k)
        ring = np.full(4, -1, dtype=np.int64)
        head = 0
        # queries in tree order: consecutive queries are close, so the previous winner is
        # a good first candidate (a tight bound early prunes most of the tree). This call
        # takes chunks phase, phase + stride, ... of ``chunk`` queries (threads interleave).
        for jj in range(n):
            if (jj // chunk) % stride != phase:
                continue
            j = perm[jj]
            for c in range(k):
                q[c] = T[j, c] + D[c]
            best = np.inf
            arg = -1
            # near band, exact
            lo = max(0, j - K + 1)
            hi = min(n, j + K)
            for i in range(lo, hi):
                v = C[i] + w_f * phi[abs(i - j)]
                if v >= best:
                    continue
                s = 0.0
                for c in range(k):
                    x = T[i, c] - q[c]
                    s += x * x
                v += w_m * np.sqrt(s)
                if v < best:
                    best = v
                    arg = i
            # warm start: the far predecessors that won for the last few queries
            for w in range(ring.shape[0]):
                i = ring[w]
                if i < 0 or abs(i - j) < K:
                    continue
                s = 0.0
                for c in range(k):
                    x = T[i, c] - q[c]
                    s += x * x
                v = C[i] + w_f * phi[abs(i - j)] + w_m * np.sqrt(s)
                if v < best:
                    best = v
                    arg = i
            # far candidates: depth-first branch and bound over the tree
            s = 0.0
            for c in range(k):
                x = centre[0, c] - q[c]
                s += x * x
            top = 0
            stack[0] = 0
            sbound[0] = nmin[0] + thr
            sdist[0] = np.sqrt(s)
            while top >= 0:
                node = stack[top]
                bnd = sbound[top]
                dq = sdist[top]
                top -= 1
                if bnd >= best:
                    continue
                if left[node] < 0:
                    off = start[node]
                    for r in range(off, end[node]):
                        ci = Cp[r]
                        if ci + thr >= best:
                            continue
                        # ||T_i - q|| >= | ||q - c|| - ||T_i - c|| |
                        lb = dq - pdist[poff[node] + r - off]
                        if lb < 0.0:
                            lb = -lb
                        if ci + thr + w_m * (lb - 2.0 * tol) >= best:
                            continue
                        i = perm[r]
                        d = abs(i - j)
                        if d < K:
                            continue
                        s = 0.0
                        for c in range(k):
                            x = Tp[r, c] - q[c]
                            s += x * x
                        v = ci + w_f * phi[d] + w_m * np.sqrt(s)
                        if v < best:
                            best = v
                            arg = i
                    continue
                a = left[node]
                b = right[node]
                sa = 0.0
                sb = 0.0
                for c in range(k):
                    x = centre[a, c] - q[c]
                    sa += x * x
                    y = centre[b, c] - q[c]
                    sb += y * y
                sa = np.sqrt(sa)
                sb = np.sqrt(sb)
                da = sa * (1.0 - 1e-12) - tol
                db = sb * (1.0 - 1e-12) - tol
                # ||T_i - q|| >= ||q - c|| - ||T_i - c||: with the node's min C, and with
                # the node's min of C(i) - w_m ||T_i - c|| (a cone bound)
                ga = da - radius[a]
                gb = db - radius[b]
                ba = max(nmin[a] + w_m * (ga if ga > 0.0 else 0.0), g[a] + w_m * da) + thr
                bb = max(nmin[b] + w_m * (gb if gb > 0.0 else 0.0), g[b] + w_m * db) + thr
                if ba <= bb:  # push the farther child first, so the nearer is searched first
                    first, fb, fd, second, sb2, sd = b, bb, sb, a, ba, sa
                else:
                    first, fb, fd, second, sb2, sd = a, ba, sa, b, bb, sb
                if fb < best:
                    top += 1
                    stack[top] = first
                    sbound[top] = fb
                    sdist[top] = fd
                if sb2 < best:
                    top += 1
                    stack[top] = second
                    sbound[top] = sb2
                    sdist[top] = sd
            out_best[j] = best
            out_arg[j] = arg
            if arg >= 0 and abs(arg - j) >= K:
                known = False
                for w in range(ring.shape[0]):
                    if ring[w] == arg:
                        known = True
                if not known:
                    ring[head] = arg
                    head = (head + 1) % ring.shape[0]


#: Threads of the compiled step (the kernel releases the GIL); 1 disables threading.
THREADS = min(2, os.cpu_count() or 1)


class TreeStep:
    """The pruned, compiled step; splits each frame's queries over :data:`THREADS` threads.

    The worker thread lives only as long as one solve: :func:`viterbi` calls
    :meth:`close`, so no thread outlives a stage.
    """

    def __init__(self, T: np.ndarray):
        self.tree = cached_tree(T)
        self._pool = None

    def close(self) -> None:
        """Stop the worker thread, if one was started."""
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None

    def __call__(self, T, D, normD, M, C, phi, w_m, w_f, K):
        n = T.shape[0]
        tr = self.tree
        V = tr.start.shape[0]
        nmin = np.empty(V)
        g = np.empty(V)
        _node_bounds(C, float(w_m), tr.perm, tr.start, tr.end, tr.poff, tr.pdist, tr.tol, nmin, g)
        Cp = C[tr.perm]
        best = np.empty(n)
        arg = np.empty(n, dtype=np.int64)
        args = (T, tr.Tp, D, C, Cp, phi, float(w_m), float(w_f), int(K), tr.perm, tr.start,
                tr.end, tr.left, tr.right, tr.centre, tr.radius, tr.poff, tr.pdist, nmin, g, tr.tol)
        if THREADS > 1 and n >= 512:
            if self._pool is None:
                from concurrent.futures import ThreadPoolExecutor

                self._pool = ThreadPoolExecutor(max_workers=THREADS - 1,
                                                thread_name_prefix="vdub-retrieval")
            # interleaved chunks balance the threads (the cost varies over the tree)
            futs = [self._pool.submit(_step_tree_impl, *args, 32, THREADS, p, best, arg)
                    for p in range(1, THREADS)]
            _step_tree_impl(*args, 32, THREADS, 0, best, arg)
            for fut in futs:
                fut.result()
        else:
            _step_tree_impl(*args, n, 1, 0, best, arg)
        return best, arg


class DenseStep:
    """Dense step: all ``n^2`` transitions, vectorised (the reference and the baseline).

    Uses ``||T_i - T_j - D||^2 = ||T_i - T_j||^2 - 2 (T_i - T_j).D + ||D||^2`` with the
    exact squared pairwise distances, so one step is a few ``n x n`` array passes.
    """

    def __init__(self, T, phi):
        n = T.shape[0]
        self.M2 = pairwise_distances(T) ** 2
        self.F = phi[np.abs(np.arange(n)[:, None] - np.arange(n)[None, :])]

    def __call__(self, T, D, normD, M, C, phi, w_m, w_f, K):
        a = T @ D
        V = self.M2 - 2.0 * a[:, None]
        V += 2.0 * a[None, :] + normD * normD
        np.maximum(V, 0.0, out=V)
        np.sqrt(V, out=V)
        V *= w_m
        V += C[:, None]
        V += w_f * self.F
        arg = np.argmin(V, axis=0)
        return V[arg, np.arange(T.shape[0])], arg


def get_step(backend: str, T: np.ndarray):
    """The step kernel for ``backend``: "numba" (pruned, compiled) or "numpy" (dense)."""
    if backend == "numba":
        if not HAVE_NUMBA:
            raise ImportError("numba is not installed")
        return TreeStep(T)
    return DenseStep(T, phi_table(T.shape[0]))


# --------------------------------------------------------------------------- driver
def viterbi(T, S, w, step, *, t0: int, t1: int, before: int | None, after: int | None,
            progress: Progress) -> tuple[np.ndarray, float]:
    """Optimal ``i(t)`` for ``t in [t0, t1)``, with optional fixed neighbours.

    Parameters
    ----------
    T, S : ndarray
        Target (n, k) and synthesised (f, k) features, float64.
    w : tuple
        ``(w_b, w_m, w_f)``.
    step : callable
        Step kernel ``step(T, D, normD, M, C, phi, w_m, w_f, K) -> (best, arg)``.
    t0, t1 : int
        The frames to solve.
    before, after : int or None
        Fixed target index at ``t0 - 1`` and at ``t1`` (None: free end).
    progress : Progress
        Updated every few frames; raises ``Cancelled``.

    Returns
    -------
    indices : ndarray, shape (t1 - t0,), int64
    cost : float
        The optimal energy of the window's own terms (unaries of ``[t0, t1)``,
        pair terms touching them), as accumulated by the DP.
    """
    w_b, w_m, w_f = w
    n = T.shape[0]
    K = min(NEAR_BAND, n)
    phi = phi_table(n)
    L = t1 - t0
    bp = np.zeros((L, n), dtype=np.int16 if n < 2**15 else np.int32 if n < 2**31 else np.int64)
    C = w_b * np.linalg.norm(T - S[t0], axis=1)
    if before is not None:
        C = C + transition_from(T, before, S[t0 - 1] - S[t0], w_m, w_f, phi)
    every = max(1, L // 50)
    try:
        for s in range(1, L):
            t = t0 + s
            D = S[t - 1] - S[t]
            best, arg = step(T, D, float(np.linalg.norm(D)), None, C, phi, w_m, w_f, K)
            bp[s] = arg
            C = best + w_b * np.linalg.norm(T - S[t], axis=1)
            if s % every == 0:
                progress.update(s, L, "retrieving target frames")
    finally:
        close = getattr(step, "close", None)
        if close is not None:
            close()
    if after is not None:
        C = C + transition_to(T, after, S[t1 - 1] - S[t1], w_m, w_f, phi)
    j = int(np.argmin(C))
    cost = float(C[j])
    out = np.empty(L, dtype=np.int64)
    for s in range(L - 1, -1, -1):
        out[s] = j
        j = int(bp[s, j])
    progress.update(L, L, "retrieving target frames")
    return out, cost
