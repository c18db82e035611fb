"""Weight transfer from the dubber to the actor (paper Eq. 2, Eq. 3; docs/method.md section 3).

The synthesised expression takes the mouth curves (set ``M``) from the dubber and
every other curve from the actor::

    e_S^t = n_T + sum_{j in M} beta*_{D,j}^t B_{T,j} + sum_{j not in M} beta_{T,j}^t B_{T,j}

with the rest-pose correction of Eq. 3, ``beta*_D = beta_D - beta_D^min + beta_T^min``.
``beta^min`` is the weight vector *over the mouth set* of minimum Euclidean norm
over the sequence, i.e. the most neutral mouth. Restricting the norm to ``M``
keeps blinks and brow raises from choosing the rest frame. The correction maps
the dubber's most neutral frame exactly onto the actor's most neutral frame.

Editor controls, applied in this order to the mouth curves:

1. optional distribution matching: each dubber curve is mapped through its own
   empirical CDF onto the actor's quantiles of the same curve (before Eq. 3);
2. Eq. 3;
3. expressiveness ``e`` and per-curve gains ``g_j`` scale the deviation from the
   actor's rest value: ``r_j + e g_j (beta_j - r_j)`` with ``r = beta_T^min``
   (gains apply to non-mouth curves too, without ``e``; frames the dubber does
   not cover keep the actor's mouth curves unscaled);
4. key-framed overrides (:class:`CurveOverride`) replace a curve between their
   first and last key;
5. clipping to [0, 1].

Where the dubber does not cover the target (``coverage`` False, see
:func:`vdub_studio.synthesis.timeline.map_to_target`), the actor's own weights
are used unchanged.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

import numpy as np

from vdub_studio.core.arrays import readonly
from vdub_studio.core.curves import CurveOverride  # the editor's overrides are part of the document (core)
from vdub_studio.core.performance import ARKIT_NAMES, MOUTH_NAMES


@dataclass(frozen=True)
class TransferResult:
    """Curves of the weight transfer, all on the target timeline, shape (n, k).

    Attributes
    ----------
    names : tuple of str
        Column names.
    raw : ndarray
        The dubber's curves as captured (mapped to the target timeline).
    corrected : ndarray
        Eq. 2 with Eq. 3 (and distribution matching when asked): mouth curves
        from the corrected dubber, the rest from the actor.
    final : ndarray
        After expressiveness, gains, overrides and clipping to [0, 1].
    mouth : tuple of str
        The mouth set taken from the dubber.
    actor_rest_frame, dubber_rest_frame : int
        The most neutral frames (minimum norm over the mouth set);
        ``dubber_rest_frame`` is -1 when ``dubber_rest`` was given.
    coverage : ndarray of bool, shape (n,)
        Frames driven by the dubber (elsewhere the actor's weights are kept).
    """

    names: tuple[str, ...]
    raw: np.ndarray
    corrected: np.ndarray
    final: np.ndarray
    mouth: tuple[str, ...]
    actor_rest_frame: int
    dubber_rest_frame: int
    coverage: np.ndarray
    overrides: tuple[CurveOverride, ...] = field(default=())

    def __post_init__(self) -> None:
        for k in ("raw", "corrected", "final"):
            object.__setattr__(self, k, readonly(getattr(self, k), np.float64))
        cov = np.ascontiguousarray(self.coverage, dtype=bool)
        cov.setflags(write=False)
        object.__setattr__(self, "coverage", cov)

    def curve(self, name: str, which: str = "final") -> np.ndarray:
        """One curve by name from ``raw``, ``corrected`` or ``final``."""
        return getattr(self, which)[:, self.names.index(name)]


def rest_frame(beta: np.ndarray, columns: np.ndarray, usable: np.ndarray | None = None) -> int:
    """Index of the frame whose weights over ``columns`` have minimum Euclidean norm."""
    norms = np.linalg.norm(np.asarray(beta, dtype=np.float64)[:, columns], axis=1)
    if usable is not None:
        norms = np.where(usable, norms, np.inf)
    return int(np.argmin(norms))


def rest_weights(beta: np.ndarray, *, mouth: Iterable[str] = MOUTH_NAMES, names: tuple[str, ...] = ARKIT_NAMES,
                 valid: np.ndarray | None = None) -> np.ndarray:
    """``beta^min`` of Eq. 3: the weight vector (all curves) of the frame whose
    mouth-set weights have minimum Euclidean norm (the most neutral mouth).

    Examples
    --------
    >>> b = np.full((3, 52), 0.5); b[1, :] = 0.1
    >>> float(rest_weights(b)[0])
    0.1
    """
    b = np.asarray(beta, dtype=np.float64)
    cols = np.array([tuple(names).index(m) for m in mouth], dtype=np.intp)
    return b[rest_frame(b, cols, None if valid is None else np.asarray(valid, bool))].copy()


def match_quantiles(source: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Map ``source`` values through their empirical CDF onto ``reference``'s quantiles.

    Monotone; the result has (approximately) ``reference``'s distribution.

    Examples
    --------
    >>> match_quantiles(np.array([0.0, 0.5, 1.0]), np.array([0.2, 0.3, 0.4])).round(2).tolist()
    [0.2, 0.3, 0.4]
    """
    src = np.asarray(source, dtype=np.float64)
    ref = np.sort(np.asarray(reference, dtype=np.float64))
    if len(src) == 0 or len(ref) == 0:
        return src.copy()
    s = np.sort(src)
    # Mid-rank CDF so that ties map to the middle of their quantile range.
    lo = np.searchsorted(s, src, side="left")
    hi = np.searchsorted(s, src, side="right")
    p = (lo + hi - 1) / 2.0 / max(len(s) - 1, 1)
    return np.interp(p, np.linspace(0.0, 1.0, len(ref)), ref)


def transfer_weights(
    actor_beta: np.ndarray,
    dubber_beta: np.ndarray,
    *,
    mouth: Iterable[str] = MOUTH_NAMES,
    names: tuple[str, ...] = ARKIT_NAMES,
    expressiveness: float = 1.0,
    gains: Mapping[str, float] | None = None,
    match_distribution: bool = False,
    overrides: Iterable[CurveOverride] | None = None,
    coverage: np.ndarray | None = None,
    actor_valid: np.ndarray | None = None,
    dubber_rest: np.ndarray | None = None,
) -> TransferResult:
    """Transfer the dubber's mouth motion onto the actor (paper Eq. 2, Eq. 3).

    Parameters
    ----------
    actor_beta : ndarray, shape (n, k)
        The actor's (target's) captured weights.
    dubber_beta : ndarray, shape (n, k)
        The dubber's weights already mapped onto the target timeline
        (:func:`~vdub_studio.synthesis.timeline.map_to_target`).
    mouth : iterable of str
        The mouth set M taken from the dubber.
    names : tuple of str
        Column names of both arrays.
    expressiveness : float
        Global factor on the mouth curves' deviation from the actor's rest pose.
    gains : dict, optional
        Per-curve gain on the deviation from the actor's rest value.
    match_distribution : bool
        Map each dubber mouth curve onto the actor's distribution of that curve.
    overrides : iterable of CurveOverride, optional
        Key-framed replacements, applied after everything else but clipping.
    coverage : ndarray of bool, shape (n,), optional
        Frames where the dubber's curves are usable (default: all).
    actor_valid : ndarray of bool, shape (n,), optional
        Frames where the actor's weights are usable, for choosing its rest
        frame and its distribution (default: all). Rows of ``actor_beta``
        holding NaN (frames without a face) are never usable and stay NaN in
        ``final``; rows of ``dubber_beta`` holding NaN are not covered.
    dubber_rest : ndarray, shape (k,), optional
        The dubber's ``beta_D^min`` taken from the whole dubber clip (see
        :func:`rest_weights`), for when its most neutral frame falls outside the
        part mapped onto the target. By default it is the most neutral covered
        frame of ``dubber_beta`` (and ``dubber_rest_frame`` says which). Ignored
        with ``match_distribution`` (the matched curves have their own rest).

    Returns
    -------
    TransferResult

    Examples
    --------
    >>> a = np.zeros((3, 52)); d = np.zeros((3, 52)); d[:, 25] = [0.1, 0.6, 0.1]
    >>> r = transfer_weights(a, d)
    >>> r.final[:, 25].round(2).tolist()
    [0.0, 0.5, 0.0]
    """
    a = np.asarray(actor_beta, dtype=np.float64)
    d = np.asarray(dubber_beta, dtype=np.float64)
    names = tuple(names)
    if a.ndim != 2 or a.shape[1] != len(names):
        raise ValueError(f"actor_beta must have shape (n, {len(names)}), got {a.shape}")
    if d.shape != a.shape:
        raise ValueError(f"dubber_beta must have the actor's shape {a.shape}, got {d.shape}")
    if expressiveness < 0:
        raise ValueError(f"expressiveness must be >= 0, got {expressiveness}")
    n = len(a)
    if n == 0:
        raise ValueError("no frames to transfer")
    mouth = tuple(mouth)
    for m in mouth:
        if m not in names:
            raise ValueError(f"unknown blendshape name {m!r} in the mouth set")
    gains = dict(gains or {})
    for g in gains:
        if g not in names:
            raise ValueError(f"unknown blendshape name {g!r} in the gains")
        if not float(gains[g]) >= 0.0:
            raise ValueError(f"the gain of {g!r} must be >= 0, got {gains[g]}")
    overrides = tuple(overrides or ())
    for o in overrides:
        if o.name not in names:
            raise ValueError(f"unknown blendshape name {o.name!r} in a curve override")
    cov = np.ones(n, bool) if coverage is None else np.asarray(coverage, bool)
    av = np.ones(n, bool) if actor_valid is None else np.asarray(actor_valid, bool)
    if cov.shape != (n,) or av.shape != (n,):
        raise ValueError(f"coverage and actor_valid must have shape ({n},)")
    a_ok = np.isfinite(a).all(axis=1)
    av = av & a_ok
    cov = cov & np.isfinite(d).all(axis=1)
    if not av.any():
        raise ValueError("the actor has no valid frame to transfer onto")

    cols = np.array([names.index(m) for m in mouth], dtype=np.intp)
    dub = d.copy()
    if match_distribution and cov.any():
        for c in cols:
            dub[cov, c] = match_quantiles(d[cov, c], a[av, c])
    t_rest = rest_frame(a, cols, av)
    d_rest = rest_frame(dub, cols, cov) if cov.any() else t_rest
    rest = a[t_rest]
    d_min = dub[d_rest, cols]
    if dubber_rest is not None and not match_distribution:
        dr = np.asarray(dubber_rest, dtype=np.float64)
        if dr.shape != (len(names),):
            raise ValueError(f"dubber_rest must have shape ({len(names)},), got {dr.shape}")
        d_min = dr[cols]
        d_rest = -1

    corrected = a.copy()
    if cov.any():
        corrected[np.ix_(cov, cols)] = dub[np.ix_(cov, cols)] - d_min + rest[cols]

    scale = np.ones((n, len(names)))
    scale[np.ix_(cov, cols)] = expressiveness
    for g, v in gains.items():
        j = names.index(g)
        if j in cols:
            scale[cov, j] *= float(v)
        else:
            scale[:, j] *= float(v)
    final = np.where(scale == 1.0, corrected, rest + scale * (corrected - rest))
    for o in overrides:
        j = names.index(o.name)
        final[:, j] = o.apply(final[:, j])
    final = np.clip(final, 0.0, 1.0)
    final[~a_ok] = np.nan
    return TransferResult(names=names, raw=d, corrected=corrected, final=final, mouth=mouth,
                          actor_rest_frame=t_rest, dubber_rest_frame=d_rest, coverage=cov, overrides=overrides)


def limit_to_actor_range(curves: np.ndarray, actor_beta: np.ndarray, *, columns: Iterable[int],
                         factor: float = 1.5, floor: float = 0.1, knee: float = 0.7,
                         actor_valid: np.ndarray | None = None) -> np.ndarray:
    """Soft-limit transferred curves to the range the actor's model has seen.

    The personalised model is fitted on the actor's own frames, so a shape the
    actor barely used (a smiling actor rarely puckers) is known only over a
    small range of its weight; driving it far beyond that range extrapolates
    the fitted displacement and exaggerates the shape. Each listed column is
    kept as it is up to a knee ``k = knee * c`` and rolled off above it,
    ``k + (c - k) * tanh((x - k) / (c - k))``, with
    ``c = max(factor * actor_p99, floor)``: the actor's own range passes
    unchanged, and no weight exceeds ``c``.

    Parameters
    ----------
    curves : ndarray, shape (n, k)
        Transferred weights (not modified).
    actor_beta : ndarray, shape (m, k)
        The actor's captured weights.
    columns : iterable of int
        Columns to limit (the mouth set).
    factor : float
        Allowed multiple of the actor's 99th-percentile weight; ``<= 0`` disables the limit.
    floor : float
        Smallest limit, so that shapes the actor never used still move a little.
    knee : float
        Fraction of the limit below which weights pass unchanged.
    actor_valid : ndarray of bool, shape (m,), optional
        Actor frames to take the range from.

    Returns
    -------
    ndarray, shape (n, k)

    Examples
    --------
    >>> actor = np.array([[0.0], [0.2]])
    >>> out = limit_to_actor_range(np.array([[0.1], [0.9]]), actor, columns=[0])
    >>> float(out[0, 0]), bool(out[1, 0] < 0.3)
    (0.1, True)
    """
    out = np.array(curves, dtype=np.float64, copy=True)
    if factor <= 0:
        return out
    a = np.asarray(actor_beta, dtype=np.float64)
    if actor_valid is not None:
        a = a[np.asarray(actor_valid, bool)]
    for c in columns:
        col = a[:, c]
        col = col[np.isfinite(col)]
        top = float(np.percentile(col, 99)) if col.size else 0.0
        lim = max(factor * top, floor)
        k = knee * lim
        x = out[:, c]
        over = np.isfinite(x) & (x > k)
        x[over] = k + (lim - k) * np.tanh((x[over] - k) / (lim - k))
    return out
