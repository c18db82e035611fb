"""The space-time retrieval energy (paper Eq. 4-8) and the result type.

Notation: ``P_T`` (n, k) holds the mouth features of the *target* frames, the
candidates; ``P_S`` (f, k) the features of the synthesised frames. A retrieval
is one target index ``i(t)`` per synthesised frame ``t``, and its energy is::

    E = w_b sum_t       ||P_T[i(t)] - P_S[t]||                                   (d_b)
      + w_m sum_{t>=1}  ||(P_T[i(t-1)] - P_T[i(t)]) - (P_S[t-1] - P_S[t])||     (d_m)
      + w_f sum_{t>=1}  1 - exp(-|i(t-1) - i(t)|)                              (d_f)

The feature units that make the paper's weights behave as in the paper are set
by :func:`~vdub_studio.synthesis.retrieval.features.mouth_features`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vdub_studio.core.arrays import readonly

from vdub_studio.core.errors import VdubError

#: The paper's weights (w_b, w_m, w_f).
DEFAULT_WEIGHTS = (1.0, 10.0, 1000.0)


@dataclass(frozen=True)
class RetrievalResult:
    """Retrieved target frames and the energy they reach.

    Attributes
    ----------
    indices : ndarray, shape (f,), int64
        ``i(t)``, the target frame retrieved for each synthesised frame.
    energy : float
        Total energy ``E`` of ``indices``.
    d_b, d_m, d_f : ndarray, shape (f,), float64
        The three terms per frame, already multiplied by their weights
        (``d_m[0] = d_f[0] = 0``); ``energy == d_b.sum() + d_m.sum() + d_f.sum()``.
    seconds : float
        Wall-clock time of the solve.
    method : str
        ``"exact"``, ``"dense"``, ``"window"`` or ``"hyperheuristic"``.
    certificate : str
        What is proven about ``energy``: ``"global-optimum"`` (exact dynamic
        programming over all frames), ``"window-optimum"`` (optimal among all
        retrievals that agree with the previous one outside the re-solved
        window), ``"lower-bound"`` (the windowed solver: ``energy`` is within
        ``gap`` of the global optimum, proven by ``lower_bound``), or ``"none"``
        (a heuristic).
    gap : float
        Certified relative gap ``(energy - lower_bound) / energy``: 0 for the
        exact solvers, NaN when nothing is certified.
    weights : tuple of float
        ``(w_b, w_m, w_f)`` used.
    window : tuple of int or None
        ``(a, b)``: the frames re-solved by a local re-solve, else None.
    lower_bound : float or None
        A proven lower bound of the global optimum's energy, where a solver
        computes one (the windowed solver); None otherwise.
    """

    indices: np.ndarray
    energy: float
    d_b: np.ndarray
    d_m: np.ndarray
    d_f: np.ndarray
    seconds: float
    method: str
    certificate: str
    gap: float
    weights: tuple[float, float, float]
    window: tuple[int, int] | None = None
    lower_bound: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "indices", readonly(np.asarray(self.indices, dtype=np.int64)))
        for name in ("d_b", "d_m", "d_f"):
            object.__setattr__(self, name, readonly(np.asarray(getattr(self, name), dtype=np.float64)))

    @property
    def n_frames(self) -> int:
        """Number of synthesised frames ``f``."""
        return int(self.indices.shape[0])

    @property
    def repeat_fraction(self) -> float:
        """Fraction of transitions with ``i(t) == i(t-1)`` (a held target frame)."""
        steps = np.abs(np.diff(self.indices))
        return float(np.mean(steps == 0)) if steps.size else 0.0

    @property
    def advance_fraction(self) -> float:
        """Fraction of transitions with ``|i(t) - i(t-1)| == 1`` (playing the target on)."""
        steps = np.abs(np.diff(self.indices))
        return float(np.mean(steps == 1)) if steps.size else 0.0

    @property
    def jump_fraction(self) -> float:
        """Fraction of transitions with ``|i(t) - i(t-1)| >= 2`` (a cut in the target)."""
        steps = np.abs(np.diff(self.indices))
        return float(np.mean(steps >= 2)) if steps.size else 0.0


def check_features(P_T, P_S) -> tuple[np.ndarray, np.ndarray]:
    """Validate and convert the two feature arrays to C-contiguous float64.

    Raises
    ------
    VdubError
        If either is not 2-D, they disagree in width, one is empty, or one
        holds a non-finite value.
    """
    T = np.ascontiguousarray(P_T, dtype=np.float64)
    S = np.ascontiguousarray(P_S, dtype=np.float64)
    for name, a in (("P_T", T), ("P_S", S)):
        if a.ndim != 2:
            raise VdubError(f"retrieval features {name} must be 2-D (frames, k), got shape {a.shape}.")
        if a.shape[0] == 0:
            raise VdubError(f"retrieval features {name} hold no frames.")
        if not np.all(np.isfinite(a)):
            raise VdubError(f"retrieval features {name} contain NaN or infinite values.")
    if T.shape[1] != S.shape[1]:
        raise VdubError(
            f"target features have {T.shape[1]} components but synthesised ones have {S.shape[1]}."
        )
    return T, S


def check_weights(w_b: float, w_m: float, w_f: float) -> tuple[float, float, float]:
    """Validate the weights (finite, non-negative)."""
    w = (float(w_b), float(w_m), float(w_f))
    for name, v in zip(("w_b", "w_m", "w_f"), w):
        if not np.isfinite(v) or v < 0:
            raise VdubError(f"retrieval weight {name} must be finite and non-negative, got {v}.")
    return w


def energy_terms(P_T, P_S, indices, *, w_b: float = 1.0, w_m: float = 10.0, w_f: float = 1000.0):
    """The weighted per-frame energy terms of a retrieval.

    Parameters
    ----------
    P_T : array_like, shape (n, k)
        Target features.
    P_S : array_like, shape (f, k)
        Synthesised features.
    indices : array_like of int, shape (f,)
        ``i(t)`` in ``[0, n)``.
    w_b, w_m, w_f : float
        Weights.

    Returns
    -------
    d_b, d_m, d_f : ndarray, shape (f,)
        Weighted terms per frame (``d_m[0] = d_f[0] = 0``).

    Examples
    --------
    >>> T = np.array([[0.0], [1.0]]); S = np.array([[0.0], [1.0]])
    >>> [float(x.sum()) for x in energy_terms(T, S, [0, 1], w_f=0.0)]
    [0.0, 0.0, 0.0]
    """
    T, S = check_features(P_T, P_S)
    w_b, w_m, w_f = check_weights(w_b, w_m, w_f)
    idx = np.asarray(indices)
    if idx.shape != (S.shape[0],):
        raise VdubError(f"retrieval indices have shape {idx.shape}, expected ({S.shape[0]},).")
    if idx.size and (idx.min() < 0 or idx.max() >= T.shape[0]):
        raise VdubError(f"retrieval indices must lie in [0, {T.shape[0]}).")
    idx = idx.astype(np.int64)
    R = T[idx]
    d_b = w_b * np.linalg.norm(R - S, axis=1)
    d_m = np.zeros(S.shape[0])
    d_f = np.zeros(S.shape[0])
    if S.shape[0] > 1:
        d_m[1:] = w_m * np.linalg.norm((R[:-1] - R[1:]) - (S[:-1] - S[1:]), axis=1)
        d_f[1:] = w_f * -np.expm1(-np.abs(np.diff(idx)).astype(np.float64))
    return d_b, d_m, d_f


def retrieval_energy(P_T, P_S, indices, *, w_b: float = 1.0, w_m: float = 10.0, w_f: float = 1000.0) -> float:
    """Total energy ``E`` of a retrieval (see :func:`energy_terms`)."""
    d_b, d_m, d_f = energy_terms(P_T, P_S, indices, w_b=w_b, w_m=w_m, w_f=w_f)
    return float(d_b.sum() + d_m.sum() + d_f.sum())


def make_result(T, S, indices, w, *, seconds, method, certificate, gap, window=None,
                lower_bound=None) -> RetrievalResult:
    """Build a :class:`RetrievalResult`, recomputing the energy from ``indices``."""
    d_b, d_m, d_f = energy_terms(T, S, indices, w_b=w[0], w_m=w[1], w_f=w[2])
    return RetrievalResult(
        indices=np.asarray(indices, dtype=np.int64), energy=float(d_b.sum() + d_m.sum() + d_f.sum()),
        d_b=d_b, d_m=d_m, d_f=d_f, seconds=float(seconds), method=method,
        certificate=certificate, gap=float(gap), weights=tuple(w), window=window,
        lower_bound=None if lower_bound is None else float(lower_bound),
    )
