"""Helpers of the retrieval validation (paper section 7.2, docs/method.md section 7).

The paper validates its retrieval on a *control* sequence: the actor recorded
saying the dubbed text. Its mouth geometry plays the synthesised sequence, the
actor's other recording supplies the candidate (target) frames, and the mouth
region of each retrieved target frame is compared with the control frame after
warping both to a common pose. The better the retrieval, the closer the two.

This module holds the pieces that need no video: the four retrieval strategies
(:func:`retrieve_strategies`), the step statistics of a retrieval
(:func:`step_fractions`), a 2-D similarity fit (:func:`fit_similarity_2d`), the
per-clip colour normalisation (:func:`colour_stats`, :func:`match_colour`) and
the PSNR of every control frame against every target frame
(:func:`psnr_matrix`). The benchmark ``vdub_studio.bench.retrieval_validation``
extracts the pose-normalised mouth images from the clips and reports.
"""

from __future__ import annotations

import numpy as np

from vdub_studio.core.errors import VdubError
from vdub_studio.core.progress import Progress, null_progress
from vdub_studio.synthesis.retrieval.energy import DEFAULT_WEIGHTS, check_features, check_weights
from vdub_studio.synthesis.retrieval.exact import solve_retrieval

__all__ = [
    "STRATEGIES",
    "closest_in_time",
    "nearest_features",
    "retrieve_strategies",
    "step_fractions",
    "fit_similarity_2d",
    "colour_stats",
    "match_colour",
    "psnr_matrix",
]

#: The strategies of the paper's validation, from the weakest to the full energy.
STRATEGIES: tuple[str, ...] = ("closest_in_time", "pca", "pca_motion", "full")


def closest_in_time(n_target: int, n_frames: int) -> np.ndarray:
    """The retrieval that ignores the mouth: ``i(t) = t`` scaled to the target length.

    Parameters
    ----------
    n_target : int
        Number of target (candidate) frames.
    n_frames : int
        Number of synthesised (control) frames.

    Returns
    -------
    ndarray of int64, shape (n_frames,)
        ``round(t * (n_target - 1) / (n_frames - 1))`` (0 for a single frame).

    Examples
    --------
    >>> closest_in_time(5, 3).tolist()
    [0, 2, 4]
    """
    n_target, n_frames = int(n_target), int(n_frames)
    if n_target < 1 or n_frames < 1:
        raise VdubError(f"need at least one target and one control frame, got {n_target} and {n_frames}.")
    if n_frames == 1:
        return np.zeros(1, dtype=np.int64)
    t = np.arange(n_frames, dtype=np.float64)
    return np.rint(t * (n_target - 1) / (n_frames - 1)).astype(np.int64)


def nearest_features(P_T, P_S) -> np.ndarray:
    """Per-frame nearest target frame in feature space (the energy with ``w_m = w_f = 0``).

    Parameters
    ----------
    P_T : array_like, shape (n, k)
    P_S : array_like, shape (f, k)

    Returns
    -------
    ndarray of int64, shape (f,)
        ``argmin_i ||P_T[i] - P_S[t]||`` (the first on ties).

    Examples
    --------
    >>> nearest_features([[0.0], [10.0]], [[9.0], [1.0]]).tolist()
    [1, 0]
    """
    T, S = check_features(P_T, P_S)
    d2 = (S * S).sum(1)[:, None] - 2.0 * S @ T.T + (T * T).sum(1)[None, :]
    return np.argmin(d2, axis=1).astype(np.int64)


def retrieve_strategies(
    P_T,
    P_S,
    *,
    weights: tuple[float, float, float] = DEFAULT_WEIGHTS,
    progress: Progress | None = None,
) -> dict[str, np.ndarray]:
    """The retrievals of the paper's validation, one per strategy.

    Parameters
    ----------
    P_T : array_like, shape (n, k)
        Target (candidate) mouth features.
    P_S : array_like, shape (f, k)
        Control (synthesised) mouth features, same basis and units.
    weights : (w_b, w_m, w_f)
        The full energy's weights (the paper's 1, 10, 1000 by default).
    progress : Progress, optional

    Returns
    -------
    dict of str -> ndarray of int64, shape (f,)
        Keys :data:`STRATEGIES`: ``closest_in_time`` (:func:`closest_in_time`),
        ``pca`` (feature distance alone, :func:`nearest_features`),
        ``pca_motion`` (``w_f = 0``, exact) and ``full`` (all three terms, exact).

    Examples
    --------
    >>> T = np.array([[0.0], [100.0], [200.0], [300.0]])
    >>> r = retrieve_strategies(T, np.array([[290.0], [210.0], [110.0]]))
    >>> r["closest_in_time"].tolist(), r["pca"].tolist(), r["full"].tolist()
    ([0, 2, 3], [3, 2, 1], [3, 2, 1])
    """
    T, S = check_features(P_T, P_S)
    w_b, w_m, w_f = check_weights(*weights)
    progress = progress or null_progress()
    out = {
        "closest_in_time": closest_in_time(T.shape[0], S.shape[0]),
        "pca": nearest_features(T, S),
    }
    progress.update(0.1, 1.0, "retrieval: + motion")
    out["pca_motion"] = solve_retrieval(T, S, w_b=w_b, w_m=w_m, w_f=0.0,
                                        progress=progress.sub(0.1, 0.55)).indices.copy()
    progress.update(0.55, 1.0, "retrieval: full energy")
    out["full"] = solve_retrieval(T, S, w_b=w_b, w_m=w_m, w_f=w_f,
                                  progress=progress.sub(0.55, 1.0)).indices.copy()
    progress.update(1.0, 1.0, "retrieval: done")
    return out


def step_fractions(indices) -> dict[str, float]:
    """How a retrieval moves through the target: held, played on, or cut.

    Parameters
    ----------
    indices : array_like of int, shape (f,)

    Returns
    -------
    dict
        ``repeat`` (``|i(t) - i(t-1)| == 0``), ``advance`` (``== 1``) and
        ``jump`` (``>= 2``) as fractions of the ``f - 1`` transitions (0 for
        ``f < 2``), and ``distinct``, the fraction of the frames that are
        distinct target frames.

    Examples
    --------
    >>> step_fractions([0, 0, 1, 5])
    {'repeat': 0.3333, 'advance': 0.3333, 'jump': 0.3333, 'distinct': 0.75}
    """
    idx = np.asarray(indices, dtype=np.int64).reshape(-1)
    steps = np.abs(np.diff(idx))
    if steps.size == 0:
        return {"repeat": 0.0, "advance": 0.0, "jump": 0.0, "distinct": 1.0 if idx.size else 0.0}
    return {
        "repeat": round(float(np.mean(steps == 0)), 4),
        "advance": round(float(np.mean(steps == 1)), 4),
        "jump": round(float(np.mean(steps >= 2)), 4),
        "distinct": round(float(np.unique(idx).size / idx.size), 4),
    }


def fit_similarity_2d(src, dst) -> np.ndarray:
    """Least-squares 2-D similarity (rotation, uniform scale, translation) from ``src`` to ``dst``.

    Parameters
    ----------
    src, dst : array_like, shape (n, 2)
        Corresponding points, ``n >= 2`` and ``src`` not all equal.

    Returns
    -------
    ndarray, shape (2, 3), float64
        ``M`` with ``dst ~= src @ M[:, :2].T + M[:, 2]``, as ``cv2.warpAffine`` takes it.

    Examples
    --------
    >>> src = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    >>> (np.round(fit_similarity_2d(src, 2 * src[:, ::-1] * [1, -1] + 5), 6) + 0.0).tolist()
    [[0.0, 2.0, 5.0], [-2.0, 0.0, 5.0]]
    """
    a = np.asarray(src, dtype=np.float64)
    b = np.asarray(dst, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != 2 or a.shape != b.shape or a.shape[0] < 2:
        raise VdubError(f"similarity needs two (n >= 2, 2) point sets, got {a.shape} and {b.shape}.")
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        raise VdubError("similarity points contain NaN or infinite values.")
    ma, mb = a.mean(0), b.mean(0)
    ac, bc = a - ma, b - mb
    var = float((ac * ac).sum())
    if var <= 0.0:
        raise VdubError("similarity source points all coincide.")
    # z = x + iy: b ~= c a with c = s e^{i theta} (least squares over complex numbers).
    za, zb = ac[:, 0] + 1j * ac[:, 1], bc[:, 0] + 1j * bc[:, 1]
    c = complex(np.vdot(za, zb) / var)
    A = np.array([[c.real, -c.imag], [c.imag, c.real]])
    return np.hstack([A, (mb - A @ ma)[:, None]])


def colour_stats(patches, mask) -> tuple[np.ndarray, np.ndarray]:
    """Per-channel mean and standard deviation of a clip's patches inside ``mask``.

    Over the whole sequence at once (not per frame, which would hide the very
    errors the validation measures).

    Parameters
    ----------
    patches : array_like, shape (f, h, w, c)
    mask : array_like of bool, shape (h, w) or (f, h, w)

    Returns
    -------
    mean, std : ndarray, shape (c,)
    """
    p = np.asarray(patches, dtype=np.float64)
    m = np.broadcast_to(np.asarray(mask, dtype=bool), p.shape[:3])
    if p.ndim != 4 or not m.any():
        raise VdubError(f"colour statistics need (f, h, w, c) patches and a non-empty mask, got {p.shape}.")
    vals = p[m]
    return vals.mean(axis=0), vals.std(axis=0)


def match_colour(patches, stats_from, stats_to) -> np.ndarray:
    """Map patches from one clip's colour statistics to another's (per channel, affine).

    Parameters
    ----------
    patches : array_like, shape (..., c)
    stats_from, stats_to : (mean, std)
        As :func:`colour_stats` returns them.

    Returns
    -------
    ndarray, float32, same shape
        ``(x - mean_from) / std_from * std_to + mean_to``.

    Examples
    --------
    >>> match_colour(np.array([[10.0], [20.0]]), ([15.0], [5.0]), ([100.0], [10.0])).ravel().tolist()
    [90.0, 110.0]
    """
    mf, sf = (np.asarray(s, dtype=np.float64) for s in stats_from)
    mt, st = (np.asarray(s, dtype=np.float64) for s in stats_to)
    gain = st / np.where(sf > 0, sf, 1.0)
    return ((np.asarray(patches, dtype=np.float64) - mf) * gain + mt).astype(np.float32)


def psnr_matrix(control, target, mask, *, peak: float = 255.0) -> np.ndarray:
    """PSNR (dB) of every control patch against every target patch, inside ``mask``.

    Parameters
    ----------
    control : array_like, shape (f, h, w, c)
    target : array_like, shape (n, h, w, c)
        Patches on the same grid (pose-normalised crops, or texture-space patches).
    mask : array_like of bool, shape (h, w)
        The pixels compared (the same for every pair).
    peak : float
        Peak signal value (255 for 8-bit images).

    Returns
    -------
    ndarray, shape (f, n), float64
        ``10 log10(peak^2 / MSE)``; ``inf`` where the patches are equal in the mask.

    Examples
    --------
    >>> a = np.zeros((1, 2, 2, 1)); b = np.stack([a[0], a[0] + 255.0])
    >>> psnr_matrix(a, b, np.ones((2, 2), bool)).tolist()
    [[inf, 0.0]]
    """
    m = np.asarray(mask, dtype=bool)
    C = np.asarray(control, dtype=np.float64)
    T = np.asarray(target, dtype=np.float64)
    if C.ndim != 4 or T.ndim != 4 or C.shape[1:] != T.shape[1:] or m.shape != C.shape[1:3]:
        raise VdubError(f"PSNR needs patches on one grid and a matching mask, got {C.shape}, {T.shape}, {m.shape}.")
    if not m.any():
        raise VdubError("the PSNR mask is empty.")
    c = C[:, m].reshape(C.shape[0], -1)
    t = T[:, m].reshape(T.shape[0], -1)
    mse = np.empty((c.shape[0], t.shape[0]))
    for row in range(c.shape[0]):
        mse[row] = np.mean((t - c[row]) ** 2, axis=1)
    with np.errstate(divide="ignore"):
        return 10.0 * np.log10(peak * peak / mse)
