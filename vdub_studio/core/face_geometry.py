"""Face geometry on the 468-vertex MediaPipe face mesh: the one place that names its landmarks.

Every layer that looks at lips (the detector of closures on the dubber's
track, the enforcer on the synthesised mesh, the quality metric on the
re-tracked composite, the renderer, retrieval and the GUI) uses the tables and
the measures defined here, so that "closed" means the same everywhere
(``docs/method.md``, section 4).

Topology
    The lip lines follow MediaPipe's ``FACEMESH_LIPS`` contour: the outer and
    inner lip lines, each as an upper and a lower half from the right mouth
    corner to the left one; :data:`INNER_LIPS` is the inner line as one closed
    loop (a polygon); the chin and jaw tables are used by the jaw warp and the
    teeth.

Measures
    :func:`mouth_width` is the distance between the outer mouth corners
    :data:`MOUTH_CORNERS` (61, 291). :func:`inner_lip_gap` is the mean signed
    distance, along the face's up direction, from the lower to the upper
    inner-lip vertex of the five pairs :data:`GAP_PAIRS`, divided by the mouth
    width: positive is open, about zero is closed, negative is pressed or rolled
    lips. In the canonical face frame (centimetres, y up) the gap is linear in
    the vertex positions, hence linear in blendshape weights:
    :func:`gap_operator` returns its coefficients.

Closed
    :func:`is_closed` is the one predicate: ``gap <= threshold``. The threshold
    says how exact the mesh is, never how the gap is measured:

    - :data:`CLOSED_RATIO` (2 %) for a synthesised mesh, which is exact; the
      enforcement guarantees it inside every bilabial event;
    - :data:`TRACKED_CLOSED_RATIO` (5 %) for a mesh re-tracked from pixels
      (MediaPipe rarely reports an exact zero for closed lips; 5 % is about
      2.5 px on a 50 px mouth), used by the quality metric;
    - :func:`closed_threshold`, adapted to one person's tracked lips, used to
      find closures on the dubber; it is never below :data:`CLOSED_RATIO`, so
      a mesh the enforcer closed is closed for the detector and for the metric.
"""

from __future__ import annotations

import numpy as np

from vdub_studio.core.performance import FaceTrack

__all__ = [
    "N_VERTICES", "OUTER_UPPER", "OUTER_LOWER", "INNER_UPPER", "INNER_LOWER", "INNER_LIPS", "LIP_INDICES",
    "UPPER_LIP", "LOWER_LIP", "GAP_PAIRS", "MOUTH_CORNERS", "INNER_CORNERS", "MOUTH_CENTRE", "NOSE_TIP",
    "EYE_CORNERS", "JAW_CONTOUR", "JAW_ANCHOR", "CLOSED_RATIO", "TRACKED_CLOSED_RATIO",
    "mouth_width", "inner_lip_gap", "is_closed", "closed_threshold", "gap_operator", "track_lip_gap",
    "track_mouth_width",
]

#: Vertices of the face mesh (MediaPipe's 478 landmarks without the 10 iris points).
N_VERTICES = 468

#: Outer lip line, upper half from the right mouth corner (61) to the left (291).
OUTER_UPPER: tuple[int, ...] = (61, 185, 40, 39, 37, 0, 267, 269, 270, 409, 291)
#: Outer lip line, lower half from 61 to 291.
OUTER_LOWER: tuple[int, ...] = (61, 146, 91, 181, 84, 17, 314, 405, 321, 375, 291)
#: Inner lip line, upper half from the inner corner 78 to 308.
INNER_UPPER: tuple[int, ...] = (78, 191, 80, 81, 82, 13, 312, 311, 310, 415, 308)
#: Inner lip line, lower half from 78 to 308.
INNER_LOWER: tuple[int, ...] = (78, 95, 88, 178, 87, 14, 317, 402, 318, 324, 308)
#: The inner lip line as one loop: the upper half from 78 to 308, then the lower half back.
INNER_LIPS: tuple[int, ...] = INNER_UPPER + INNER_LOWER[-2:0:-1]

#: All 40 lip landmarks (outer and inner lines), sorted.
LIP_INDICES: tuple[int, ...] = tuple(sorted(set(OUTER_UPPER + OUTER_LOWER + INNER_UPPER + INNER_LOWER)))
#: Vertices of the upper lip (outer and inner line, without the corners), and of the lower lip.
UPPER_LIP: tuple[int, ...] = tuple(sorted(set(OUTER_UPPER[1:-1] + INNER_UPPER[1:-1])))
LOWER_LIP: tuple[int, ...] = tuple(sorted(set(OUTER_LOWER[1:-1] + INNER_LOWER[1:-1])))

#: Upper/lower inner-lip vertex pairs whose mean vertical distance is the gap.
GAP_PAIRS: tuple[tuple[int, int], ...] = ((13, 14), (82, 87), (81, 178), (312, 317), (311, 402))
#: The outer mouth corners; their distance is the mouth width.
MOUTH_CORNERS: tuple[int, int] = (OUTER_UPPER[0], OUTER_UPPER[-1])
#: The inner mouth corners (ends of the inner lip line).
INNER_CORNERS: tuple[int, int] = (INNER_UPPER[0], INNER_UPPER[-1])
#: Midpoints of the upper (13) and the lower (14) inner lip.
MOUTH_CENTRE: tuple[int, int] = GAP_PAIRS[0]
#: Nose tip landmarks.
NOSE_TIP: tuple[int, ...] = (1, 4)
#: Outer and inner eye corners (right 33 and 133, left 263 and 362).
EYE_CORNERS: tuple[int, ...] = (33, 263, 133, 362)
#: Face-oval landmarks of the lower face, ear to ear through the chin (152).
JAW_CONTOUR: tuple[int, ...] = (172, 136, 150, 149, 176, 148, 152, 377, 400, 378, 379, 365, 397)
#: Chin vertices whose mean displacement carries the lower teeth with the jaw.
JAW_ANCHOR: tuple[int, ...] = (152, 148, 377, 175, 199)

#: Closed on an exact (synthesised) mesh: the gap is at most 2 % of the mouth width.
CLOSED_RATIO = 0.02
#: Closed on a mesh tracked from pixels: the tracker's noise floor, 5 % of the mouth width.
TRACKED_CLOSED_RATIO = 0.05

_CEILING = 0.08


def _as_frames(vertices: np.ndarray, dims: tuple[int, ...] = (3,)) -> tuple[np.ndarray, bool]:
    v = np.asarray(vertices, dtype=np.float64)
    single = v.ndim == 2
    if single:
        v = v[None]
    if v.ndim != 3 or v.shape[2] not in dims or v.shape[1] < N_VERTICES:
        want = " or ".join(str(d) for d in dims)
        raise ValueError(f"vertices must have shape (f, 468, {want}) or (468, {want}), got {np.shape(vertices)}")
    return v, single


def mouth_width(vertices: np.ndarray) -> np.ndarray:
    """Distance between the outer mouth corners :data:`MOUTH_CORNERS` (61 and 291).

    Parameters
    ----------
    vertices : ndarray, shape (f, >=468, 2 or 3) or (>=468, 2 or 3)
        Mesh vertices (centimetres) or landmarks (pixels; pass ``[..., :2]``
        for the width in the image plane).

    Returns
    -------
    ndarray, shape (f,) (or a float for a single frame)

    Examples
    --------
    >>> v = np.zeros((468, 2)); v[291] = (3.0, 4.0)
    >>> mouth_width(v)
    5.0
    """
    v, single = _as_frames(vertices, (2, 3))
    w = np.linalg.norm(v[:, MOUTH_CORNERS[1]] - v[:, MOUTH_CORNERS[0]], axis=-1)
    return float(w[0]) if single else w


def inner_lip_gap(vertices: np.ndarray, *, up: np.ndarray | tuple[float, float, float] = (0.0, 1.0, 0.0),
                  normalise: bool = True) -> np.ndarray:
    """Inner-lip gap per frame: the mean signed distance, along ``up``, from the
    lower to the upper inner-lip vertex of each pair in :data:`GAP_PAIRS`.

    Positive means open; about zero means closed; negative means the lower inner
    lip is above the upper one (pressed or rolled lips). Non-finite vertices
    give a NaN gap.

    Parameters
    ----------
    vertices : ndarray, shape (f, >=468, 3) or (>=468, 3)
        Mesh vertices or landmarks. The canonical face frame (y up) is the
        default; for pixel landmarks (y down) pass ``up=(0, -1, 0)``.
    up : 3-vector
        The face's up direction in the coordinates of ``vertices``.
    normalise : bool
        Divide by the mouth width (:func:`mouth_width`), so the result is
        unit-free (compare it with :func:`is_closed`).

    Returns
    -------
    ndarray, shape (f,) (or a float for a single frame)

    Examples
    --------
    >>> v = np.zeros((468, 3)); v[291, 0] = 5.0
    >>> for a, b in GAP_PAIRS: v[a, 1] = 0.5
    >>> round(inner_lip_gap(v), 3)
    0.1
    """
    v, single = _as_frames(vertices)
    u = np.asarray(up, dtype=np.float64)
    u = u / np.linalg.norm(u)
    upper = v[:, [a for a, _ in GAP_PAIRS]]
    lower = v[:, [b for _, b in GAP_PAIRS]]
    gap = ((upper - lower) @ u).mean(axis=1)
    if normalise:
        gap = gap / np.maximum(mouth_width(v), 1e-9)
    return float(gap[0]) if single else gap


def is_closed(gap: np.ndarray | float, threshold: float = CLOSED_RATIO) -> np.ndarray | bool:
    """Whether the lips are closed: the gap (:func:`inner_lip_gap`) is at most ``threshold``.

    A NaN gap (no face) is not closed.

    Parameters
    ----------
    gap : float or ndarray
        Inner-lip gap over mouth width.
    threshold : float
        :data:`CLOSED_RATIO` for a synthesised mesh (the default),
        :data:`TRACKED_CLOSED_RATIO` for a re-tracked one, or a person's
        :func:`closed_threshold`.

    Returns
    -------
    bool or ndarray of bool

    Examples
    --------
    >>> is_closed(0.01), is_closed(0.03), is_closed(0.03, TRACKED_CLOSED_RATIO)
    (True, False, True)
    >>> is_closed(np.array([np.nan, -0.01])).tolist()
    [False, True]
    """
    g = np.asarray(gap, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        out = np.isfinite(g) & (g <= threshold)
    return bool(out) if out.ndim == 0 else out


def closed_threshold(gap: np.ndarray, *, ceiling: float = _CEILING) -> float:
    """A closed-lip threshold adapted to one person's tracked lips.

    20 % of the way from the 5th to the 90th percentile of their gap, never
    above ``ceiling`` and never below :data:`CLOSED_RATIO` (so whatever is
    closed on an exact mesh is closed here too).

    Parameters
    ----------
    gap : ndarray, shape (f,)
        :func:`inner_lip_gap` per frame of one person's track (NaN: no face).
    ceiling : float

    Returns
    -------
    float

    Examples
    --------
    >>> closed_threshold(np.r_[np.zeros(10), np.full(90, 0.25)])
    0.05
    """
    g = np.asarray(gap, dtype=np.float64)
    g = g[np.isfinite(g)]
    if g.size == 0:
        return CLOSED_RATIO
    lo, hi = np.percentile(g, [5, 90])
    thr = lo + 0.2 * (hi - lo) if hi > lo else lo * 1.1
    return float(min(max(thr, CLOSED_RATIO), max(ceiling, CLOSED_RATIO)))


def gap_operator(n_vertices: int = N_VERTICES, *,
                 up: np.ndarray | tuple[float, float, float] = (0.0, 1.0, 0.0)) -> np.ndarray:
    """Coefficients ``G`` (n_vertices, 3) with ``inner_lip_gap(X, normalise=False) == (G * X).sum()``.

    Because the gap is linear in the vertices, it is linear in the weights of a
    linear blendshape model: ``gap(n + B beta) = <G, n> + sum_j beta_j <G, B_j>``.

    Examples
    --------
    >>> v = np.random.default_rng(0).normal(size=(468, 3))
    >>> bool(np.isclose((gap_operator() * v).sum(), inner_lip_gap(v, normalise=False)))
    True
    """
    u = np.asarray(up, dtype=np.float64)
    u = u / np.linalg.norm(u)
    g = np.zeros((n_vertices, 3))
    for a, b in GAP_PAIRS:
        g[a] += u / len(GAP_PAIRS)
        g[b] -= u / len(GAP_PAIRS)
    return g



def track_lip_gap(track: FaceTrack) -> np.ndarray:
    """:func:`inner_lip_gap` of every frame of a track's canonical mesh, NaN where the face is invalid.

    Parameters
    ----------
    track : FaceTrack

    Returns
    -------
    ndarray, shape (f,), float64
    """
    c = np.asarray(track.canonical, dtype=np.float64)
    valid = np.asarray(track.valid, dtype=bool) & np.isfinite(c[:, :N_VERTICES]).all(axis=(1, 2))
    gap = np.full(len(c), np.nan)
    if valid.any():
        gap[valid] = inner_lip_gap(c[valid])
    return gap


def track_mouth_width(track: FaceTrack) -> np.ndarray:
    """:func:`mouth_width` of every frame of a track's canonical mesh (cm), NaN where the face is invalid.

    Parameters
    ----------
    track : FaceTrack

    Returns
    -------
    ndarray, shape (f,), float64
    """
    c = np.asarray(track.canonical, dtype=np.float64)
    w = np.full(len(c), np.nan)
    if len(c):
        w = np.asarray(mouth_width(c), dtype=np.float64).reshape(-1)
    w[~np.asarray(track.valid, dtype=bool) | ~np.isfinite(w)] = np.nan
    return w
