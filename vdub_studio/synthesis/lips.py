"""Lip geometry on the 468-vertex MediaPipe face mesh, shared by synthesis and measurement.

The mouth is *closed* when the inner-lip gap is about zero. The gap is measured
on mesh vertices (never inferred from blendshape names): the mean signed
vertical distance between five pairs of upper and lower inner-lip vertices,
divided by the mouth width (the distance between the mouth corners 61 and 291).

Indices follow MediaPipe's ``FACEMESH_LIPS`` contour (outer and inner lip
lines). In the canonical face frame (centimetres, y up) the gap is linear in the
vertex positions, hence linear in blendshape weights: :func:`gap_operator`
returns its coefficients, which the closure enforcement uses to solve a small
least-squares problem per frame.
"""

from __future__ import annotations

import numpy as np

#: Outer lip line, upper half from the right mouth corner (61) to the left (291).
OUTER_UPPER: tuple[int, ...] = (61, 185, 40, 39, 37, 0, 267, 269, 270, 409, 291)
#: Outer lip line, lower half from 61 to 291.
OUTER_LOWER: tuple[int, ...] = (61, 146, 91, 181, 84, 17, 314, 405, 321, 375, 291)
#: Inner lip line, upper half from the inner corner 78 to 308.
INNER_UPPER: tuple[int, ...] = (78, 191, 80, 81, 82, 13, 312, 311, 310, 415, 308)
#: Inner lip line, lower half from 78 to 308.
INNER_LOWER: tuple[int, ...] = (78, 95, 88, 178, 87, 14, 317, 402, 318, 324, 308)

#: All 40 lip landmarks (used for the lip R^2 of the face model).
LIP_INDICES: tuple[int, ...] = tuple(sorted(set(OUTER_UPPER + OUTER_LOWER + INNER_UPPER + INNER_LOWER)))

#: Upper/lower inner-lip vertex pairs whose mean vertical distance is the gap.
GAP_PAIRS: tuple[tuple[int, int], ...] = ((13, 14), (82, 87), (81, 178), (312, 317), (311, 402))
#: The mouth corners whose distance is the mouth width.
MOUTH_CORNERS: tuple[int, int] = (61, 291)
#: Nose tip landmarks (the mouth mask is extended to them).
NOSE_TIP: tuple[int, ...] = (1, 4)

#: Inner lip vertices of the upper lip (without the corners), and of the lower lip.
UPPER_LIP: tuple[int, ...] = tuple(sorted(set(OUTER_UPPER[1:-1] + INNER_UPPER[1:-1])))
LOWER_LIP: tuple[int, ...] = tuple(sorted(set(OUTER_LOWER[1:-1] + INNER_LOWER[1:-1])))

#: The mouth is closed when the gap is at most this fraction of the mouth width.
CLOSED_RATIO = 0.02

_UP = np.array([0.0, 1.0, 0.0])


def _as_frames(vertices: np.ndarray) -> tuple[np.ndarray, bool]:
    v = np.asarray(vertices, dtype=np.float64)
    single = v.ndim == 2
    if single:
        v = v[None]
    if v.ndim != 3 or v.shape[2] != 3 or v.shape[1] < 468:
        raise ValueError(f"vertices must have shape (f, 468, 3) or (468, 3), got {np.shape(vertices)}")
    return v, single


def mouth_width(vertices: np.ndarray) -> np.ndarray:
    """Distance between the mouth corners 61 and 291.

    Parameters
    ----------
    vertices : ndarray, shape (f, >=468, 3) or (>=468, 3)

    Returns
    -------
    ndarray, shape (f,) (or a float for a single frame)
    """
    v, single = _as_frames(vertices)
    w = np.linalg.norm(v[:, MOUTH_CORNERS[1]] - v[:, MOUTH_CORNERS[0]], axis=-1)
    return float(w[0]) if single else w


def inner_lip_gap(vertices: np.ndarray, *, up: np.ndarray | tuple[float, float, float] = (0.0, 1.0, 0.0),
                  normalise: bool = True) -> np.ndarray:
    """Inner-lip gap per frame: the mean signed distance, along ``up``, from the
    lower to the upper inner-lip vertex of each pair in :data:`GAP_PAIRS`.

    Positive means open; about zero means closed; negative means the lower inner
    lip is above the upper one (pressed or rolled lips).

    Parameters
    ----------
    vertices : ndarray, shape (f, >=468, 3) or (>=468, 3)
        Mesh vertices or landmarks. The canonical face frame (y up) is the
        default; for pixel landmarks (y down) pass ``up=(0, -1, 0)``.
    up : 3-vector
        The face's up direction in the coordinates of ``vertices``.
    normalise : bool
        Divide by the mouth width (:func:`mouth_width`), so the result is
        unit-free (``<= CLOSED_RATIO`` means closed).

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


def gap_operator(n_vertices: int = 468, *, up: np.ndarray | tuple[float, float, float] = (0.0, 1.0, 0.0)) -> np.ndarray:
    """Coefficients ``G`` (n_vertices, 3) with ``inner_lip_gap(X, normalise=False) == (G * X).sum()``.

    Because the gap is linear in the vertices, it is linear in the weights of a
    linear blendshape model: ``gap(n + B beta) = <G, n> + sum_j beta_j <G, B_j>``.
    """
    u = np.asarray(up, dtype=np.float64)
    u = u / np.linalg.norm(u)
    g = np.zeros((n_vertices, 3))
    for a, b in GAP_PAIRS:
        g[a] += u / len(GAP_PAIRS)
        g[b] -= u / len(GAP_PAIRS)
    return g


def lower_lip_operator(n_vertices: int = 468, *, up: np.ndarray | tuple[float, float, float] = (0.0, 1.0, 0.0)) -> np.ndarray:
    """Coefficients of the mean height (along ``up``) of the lower inner-lip vertices of :data:`GAP_PAIRS`."""
    u = np.asarray(up, dtype=np.float64)
    u = u / np.linalg.norm(u)
    g = np.zeros((n_vertices, 3))
    for _, b in GAP_PAIRS:
        g[b] += u / len(GAP_PAIRS)
    return g
