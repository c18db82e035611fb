"""Weighted similarity Procrustes (Umeyama 1991), batched over frames."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Similarity:
    """Per-frame similarity transforms ``y ~= scale * x @ rotation.T + translation``.

    Attributes
    ----------
    rotation : ndarray, shape (f, 3, 3)
        Proper rotations (determinant +1).
    scale : ndarray, shape (f,)
    translation : ndarray, shape (f, 3)
    residual : ndarray, shape (f,)
        Weighted RMS distance between ``y`` and the mapped ``x``, in units of ``x``
        (that is, divided by ``scale``).
    """

    rotation: np.ndarray
    scale: np.ndarray
    translation: np.ndarray
    residual: np.ndarray

    def apply(self, x: np.ndarray) -> np.ndarray:
        """Map points ``x`` of shape (f, n, 3) (or (n, 3), broadcast) forward."""
        return self.scale[:, None, None] * np.einsum("fij,fnj->fni", self.rotation, np.broadcast_to(
            x, (len(self.scale),) + x.shape[-2:])) + self.translation[:, None, :]

    def invert(self, y: np.ndarray) -> np.ndarray:
        """Map points ``y`` of shape (f, n, 3) back: ``(y - t) @ R / s``."""
        return np.einsum("fni,fij->fnj", y - self.translation[:, None, :], self.rotation) / self.scale[:, None, None]


def fit_similarity(x: np.ndarray, y: np.ndarray, weights: np.ndarray | None = None) -> Similarity:
    """Least-squares similarity transform from ``x`` to ``y`` for every frame.

    Minimises ``sum_i w_i |y_i - (s R x_i + t)|^2`` with ``R`` a proper rotation
    (Umeyama's closed form via one SVD of the weighted cross-covariance).

    Parameters
    ----------
    x : ndarray, shape (n, 3) or (f, n, 3)
        Source points (for example the canonical mesh's rigid points).
    y : ndarray, shape (f, n, 3)
        Target points per frame. Frames containing NaN give NaN results.
    weights : ndarray, shape (n,), optional
        Non-negative point weights (normalised internally); uniform by default.

    Returns
    -------
    Similarity

    Examples
    --------
    >>> x = np.array([[0., 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    >>> sim = fit_similarity(x, (2 * x + 3)[None])
    >>> round(float(sim.scale[0]), 6), np.round(sim.translation[0], 6).tolist()
    (2.0, [3.0, 3.0, 3.0])
    """
    y = np.asarray(y, dtype=np.float64)
    if y.ndim != 3 or y.shape[-1] != 3:
        raise ValueError(f"y must have shape (f, n, 3), got {y.shape}")
    f, n, _ = y.shape
    x = np.broadcast_to(np.asarray(x, dtype=np.float64), (f, n, 3))
    w = np.ones(n) if weights is None else np.asarray(weights, dtype=np.float64)
    if w.shape != (n,) or np.any(w < 0) or not np.any(w > 0):
        raise ValueError(f"weights must be {n} non-negative numbers, not all zero")
    w = w / w.sum()
    mx = np.einsum("n,fnk->fk", w, x)
    my = np.einsum("n,fnk->fk", w, y)
    xc = x - mx[:, None]
    yc = y - my[:, None]
    var_x = np.einsum("n,fnk,fnk->f", w, xc, xc)
    cov = np.einsum("n,fni,fnj->fij", w, yc, xc)
    bad = ~np.isfinite(cov).all(axis=(1, 2)) | ~(var_x > 0)
    cov[bad] = np.eye(3)
    var_x = np.where(bad, 1.0, var_x)
    u, d, vt = np.linalg.svd(cov)
    sign = np.sign(np.linalg.det(u) * np.linalg.det(vt))
    sign[sign == 0] = 1.0
    corr = np.ones((f, 3))
    corr[:, 2] = sign
    rot = np.einsum("fij,fj,fjk->fik", u, corr, vt)
    scale = np.einsum("fj,fj->f", d, corr) / var_x
    trans = my - scale[:, None] * np.einsum("fij,fj->fi", rot, mx)
    pred = scale[:, None, None] * np.einsum("fij,fnj->fni", rot, x) + trans[:, None]
    resid = np.sqrt(np.einsum("n,fn->f", w, ((y - pred) ** 2).sum(-1))) / np.where(scale > 0, scale, np.nan)
    rot[bad] = np.nan
    scale[bad] = np.nan
    trans[bad] = np.nan
    resid[bad] = np.nan
    return Similarity(rotation=rot, scale=scale, translation=trans, residual=resid)
