"""Mouth features for retrieval: PCA of the target's mouth-region geometry (paper 5.1.4).

Units (why they matter)
-----------------------
The energy weights w_b = 1, w_m = 10, w_f = 1000 only mean what they meant in the
paper if the feature distances have the paper's magnitude. The frame term makes
holding one target frame free (``d_f = 0``), playing the target on by one frame
cost ``w_f (1 - e^-1) ~= 632`` and any cut ``~= 1000``. If feature distances are
small next to that (raw blendshape weights, or centimetres on ~100 landmarks),
the optimum freezes on one target frame for the whole shot; if they are huge,
the frame term is irrelevant and the result flickers.

The paper's geometry was a dense mesh in millimetres: the norm of a stacked
difference of thousands of vertices, so a typical frame-to-frame mouth motion had
a norm of the order of a hundred. Our landmark sets are far sparser, so a metric
unit cannot carry over. Instead :func:`mouth_features` fixes the unit by the
target's own motion:

    **one feature unit = 1 / MOTION_UNIT of the median frame-to-frame motion of the
    target's mouth** (norm of the difference of consecutive PCA coordinates),

i.e. after scaling, ``median_t ||P_T[t] - P_T[t-1]|| == MOTION_UNIT`` (= 100). Then
following the source's motion with the target's (``w_m * median motion ~= 1000``)
is worth about one cut per frame of motion mismatch, and playing on (632) beats
holding a frame whenever the dubber's mouth moves by more than about 0.6 of a
typical step. The value was calibrated on the real clips with the repeat / jump
fractions of the optimum (``docs/retrieval.md``). A target whose mouth barely
moves (median motion below 1 % of its spread) is scaled by its spread instead,
``spread == SPREAD_RATIO * MOTION_UNIT``, the ratio measured on talking clips.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vdub_studio.core.errors import VdubError
from vdub_studio.core.face_geometry import LIP_INDICES

#: Median frame-to-frame motion of the target, in feature units.
MOTION_UNIT = 100.0

#: Typical (RMS) spread of talking-mouth geometry over its median frame-to-frame motion.
SPREAD_RATIO = 4.5



def mouth_region_indices(rest_vertices, *, radius: float = 1.2, lips=LIP_INDICES) -> np.ndarray:
    """Landmarks of the mouth region: the lips and every vertex near them.

    Parameters
    ----------
    rest_vertices : array_like, shape (468, 3)
        The canonical (rest) mesh, in centimetres.
    radius : float
        A vertex belongs to the region when it lies within ``radius`` (cm) of a lip landmark.
    lips : sequence of int
        The lip landmarks (by default all 40 of the outer and inner lip lines).

    Returns
    -------
    ndarray of int
        Sorted landmark indices (the lips included).
    """
    V = np.asarray(rest_vertices, dtype=np.float64)
    if V.ndim != 2 or V.shape[1] != 3 or V.shape[0] <= max(lips):
        raise VdubError(f"rest mesh must have shape (>= {max(lips) + 1}, 3), got {V.shape}.")
    d = np.linalg.norm(V[:, None, :] - V[list(lips)][None, :, :], axis=2).min(axis=1)
    return np.flatnonzero(d <= radius)


@dataclass(frozen=True)
class MouthPCA:
    """A PCA basis of mouth geometry in retrieval units, and the features it produced.

    ``features = scale * (geometry.reshape(f, -1) - mean) @ components.T``.

    Attributes
    ----------
    mean : ndarray, shape (d,)
        Mean of the flattened target geometry (input units).
    components : ndarray, shape (k, d)
        Orthonormal principal directions, by decreasing variance.
    explained : ndarray, shape (k,)
        Fraction of the target's variance each component explains.
    scale : float
        Feature units per input unit (see the module docstring).
    features : ndarray, shape (f, k)
        The features of the geometry this object was built from.
    """

    mean: np.ndarray
    components: np.ndarray
    explained: np.ndarray
    scale: float
    features: np.ndarray

    def __post_init__(self) -> None:
        for name in ("mean", "components", "explained", "features"):
            a = np.ascontiguousarray(getattr(self, name), dtype=np.float64)
            a.setflags(write=False)
            object.__setattr__(self, name, a)

    @property
    def n_components(self) -> int:
        """Number of kept components ``k``."""
        return int(self.components.shape[0])

    @property
    def explained_total(self) -> float:
        """Fraction of the target's variance the kept components explain."""
        return float(self.explained.sum())

    def project(self, geometry) -> np.ndarray:
        """Features of other geometry (e.g. the synthesised mouth) in this basis and unit.

        Parameters
        ----------
        geometry : array_like, shape (f, m, 3) or (f, d)
            Same vertices (and units) as the target geometry.

        Returns
        -------
        ndarray, shape (f, k)
        """
        X = _flatten(geometry, "geometry")
        if X.shape[1] != self.mean.shape[0]:
            raise VdubError(
                f"geometry has {X.shape[1]} coordinates per frame, the PCA basis {self.mean.shape[0]}."
            )
        return self.scale * ((X - self.mean) @ self.components.T)


def _flatten(geometry, name: str) -> np.ndarray:
    X = np.asarray(geometry, dtype=np.float64)
    if X.ndim == 3:
        X = X.reshape(X.shape[0], -1)
    if X.ndim != 2 or X.shape[0] == 0 or X.shape[1] == 0:
        raise VdubError(f"mouth {name} must have shape (frames, m, 3) or (frames, d), got {np.shape(geometry)}.")
    if not np.all(np.isfinite(X)):
        raise VdubError(f"mouth {name} contains NaN or infinite values (drop untracked frames first).")
    return X


def unit_scale(Z: np.ndarray, motion_unit: float = MOTION_UNIT) -> float:
    """The scale that puts PCA coordinates ``Z`` (input units) into retrieval units."""
    spread = float(np.sqrt(np.sum(np.var(Z, axis=0)))) if Z.shape[0] else 0.0
    motion = float(np.median(np.linalg.norm(np.diff(Z, axis=0), axis=1))) if Z.shape[0] > 1 else 0.0
    if motion > 0.01 * spread and motion > 0.0:
        return motion_unit / motion
    if spread > 0.0:
        return SPREAD_RATIO * motion_unit / spread
    return 1.0


def mouth_features(
    canonical_mouth,
    *,
    variance: float = 0.99,
    basis: MouthPCA | None = None,
    motion_unit: float = MOTION_UNIT,
) -> MouthPCA:
    """Fit the PCA of the target's mouth geometry (or reuse one) and compute features.

    Parameters
    ----------
    canonical_mouth : array_like, shape (f, m, 3) or (f, d)
        Mouth-region geometry per frame in the canonical (pose-free) frame, e.g.
        ``track.canonical[:, mouth_region_indices(mesh.vertices)]``.
    variance : float
        Keep the fewest components whose cumulative explained variance reaches
        this fraction (the paper's 99 %).
    basis : MouthPCA, optional
        Reuse this basis, mean and unit (to project the synthesised geometry
        like the target's); ``variance`` and ``motion_unit`` are then ignored.
    motion_unit : float
        The target's median frame-to-frame motion in feature units (module
        docstring); change it only to study the calibration.

    Returns
    -------
    MouthPCA
        With ``features`` of ``canonical_mouth`` in retrieval units (module docstring).

    Raises
    ------
    VdubError
        On malformed geometry or ``variance`` outside (0, 1].

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> geo = rng.normal(size=(50, 4, 3)) * [1.0, 0.1, 0.01]
    >>> pca = mouth_features(geo)
    >>> pca.explained_total >= 0.99
    True
    >>> bool(np.isclose(np.median(np.linalg.norm(np.diff(pca.features, axis=0), axis=1)), MOTION_UNIT))
    True
    """
    X = _flatten(canonical_mouth, "geometry")
    if basis is not None:
        return MouthPCA(basis.mean, basis.components, basis.explained, basis.scale, basis.project(X))
    if not (0.0 < variance <= 1.0):
        raise VdubError(f"PCA variance fraction must lie in (0, 1], got {variance}.")
    if not (np.isfinite(motion_unit) and motion_unit > 0):
        raise VdubError(f"retrieval motion unit must be positive, got {motion_unit}.")
    mean = X.mean(axis=0)
    Xc = X - mean
    _, sv, Vt = np.linalg.svd(Xc, full_matrices=False)
    var = sv**2
    total = float(var.sum())
    if total <= 0.0:
        k = 1
        frac = np.ones(1)
    else:
        frac = var / total
        k = int(np.searchsorted(np.cumsum(frac), variance * (1.0 - 1e-12)) + 1)
        k = min(k, len(frac))
    comps = Vt[:k]
    Z = Xc @ comps.T
    s = unit_scale(Z, motion_unit)
    return MouthPCA(mean=mean, components=comps, explained=frac[:k], scale=s, features=s * Z)
