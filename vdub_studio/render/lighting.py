"""Normals, spherical-harmonic lighting, and albedo/lighting estimation (paper Eq. 9).

Skin is modelled as Lambertian under distant lighting expressed in second-order
real spherical harmonics: the shading of a texel with unit normal ``n`` in
colour channel ``c`` is ``sh_basis(n) @ sh[:, c]`` (9 coefficients per channel),
and its colour is ``albedo[c] * shading[c]``.

Normals are expressed in the frame's camera coordinates, i.e. the pixel frame
of :mod:`vdub_studio.core.performance` (x right, y down, z away from the
camera). A surface facing the camera has a normal with negative z.

Lighting choice
---------------
:func:`estimate_albedo_lighting` estimates one albedo per texel (constant over
time, as in the paper) and, by default, **one global lighting** for the shot:
the light is fixed in the camera frame, and the head's motion is what varies the
normals. That choice makes the estimation a single streamed pass over the
frames: per texel it accumulates the normal-equation statistics
``sum_t H H^T`` and ``sum_t I H`` (``H`` = SH basis of the texel's normal at
frame ``t``), then alternates exact least-squares updates of the lighting and
of the albedo on those statistics, with no further pass over the video.
``lighting="per_frame"`` instead fits one lighting per frame (for shots whose
light changes); it needs a re-iterable source and one pass per iteration.

The albedo/lighting scale ambiguity (``albedo * k``, ``sh / k`` per channel) is
fixed by making the constant (DC) term of the shading equal to 1, so the
albedo is in the units of the textures.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np

from vdub_studio.core.progress import Progress, null_progress

__all__ = [
    "SH_COUNT",
    "Subdivision",
    "AlbedoLighting",
    "vertex_normals",
    "subdivide",
    "sh_basis",
    "shade",
    "estimate_albedo_lighting",
    "normalize",
]

#: Number of second-order SH coefficients per colour channel.
SH_COUNT = 9
_Y00 = 0.28209479177387814
_C1 = 0.4886025119029199
_C2 = 1.0925484305920792
_C3 = 0.31539156525252005
_C4 = 0.5462742152960396

_IU, _JU = np.triu_indices(SH_COUNT)
_PACK = np.zeros((SH_COUNT, SH_COUNT), dtype=np.int64)
_PACK[_IU, _JU] = np.arange(len(_IU))
_PACK[_JU, _IU] = np.arange(len(_IU))


def normalize(vectors: np.ndarray, *, eps: float = 1e-12) -> np.ndarray:
    """Unit vectors along the last axis (zero vectors stay zero)."""
    v = np.asarray(vectors, dtype=np.float32)
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.where(n > eps, v / np.maximum(n, eps), 0.0).astype(np.float32)


def vertex_normals(vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Area-weighted vertex normals, oriented by the triangles' winding.

    Parameters
    ----------
    vertices : ndarray, shape (v, 3)
    triangles : ndarray, shape (t, 3), int

    Returns
    -------
    ndarray, shape (v, 3), float32
        Unit normals (zero for vertices on no triangle). For counter-clockwise
        triangles (seen from outside) in a right-handed frame they point outwards.

    Examples
    --------
    >>> import numpy as np
    >>> v = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    >>> vertex_normals(v, np.array([[0, 1, 2]]))[0].tolist()
    [0.0, 0.0, 1.0]
    """
    v = np.asarray(vertices, dtype=np.float64)
    t = np.asarray(triangles)
    if v.ndim != 2 or v.shape[1] != 3:
        raise ValueError(f"vertices must have shape (v, 3), got {v.shape}")
    if t.ndim != 2 or t.shape[1] != 3 or (t.size and (t.min() < 0 or t.max() >= len(v))):
        raise ValueError("triangles must be (t, 3) indices into vertices")
    fn = np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])
    acc = np.zeros((len(v), 3))
    for k in range(3):
        for c in range(3):
            acc[:, c] += np.bincount(t[:, k], weights=fn[:, c], minlength=len(v))
    return normalize(acc)


@dataclass(frozen=True)
class Subdivision:
    """One level of midpoint subdivision (each triangle split into four).

    Attributes
    ----------
    n_vertices : int
        Vertex count of the original mesh.
    edges : ndarray, shape (e, 2), int32
        Unique edges; new vertex ``n_vertices + i`` is the midpoint of edge ``i``.
    triangles : ndarray, shape (4 t, 3), int32
        Triangles of the subdivided mesh (same winding as the original).
    """

    n_vertices: int
    edges: np.ndarray
    triangles: np.ndarray

    def apply(self, per_vertex: np.ndarray) -> np.ndarray:
        """Per-vertex values of the subdivided mesh (midpoints are edge means).

        Works for positions, UVs, colours or normals (renormalise normals after).
        """
        a = np.asarray(per_vertex)
        if a.shape[0] != self.n_vertices:
            raise ValueError(f"per_vertex has {a.shape[0]} rows, the mesh has {self.n_vertices} vertices")
        mid = 0.5 * (a[self.edges[:, 0]] + a[self.edges[:, 1]])
        return np.concatenate([a, mid.astype(a.dtype, copy=False)], axis=0)


def subdivide(triangles: np.ndarray, n_vertices: int) -> Subdivision:
    """Build a 1-level midpoint subdivision of a triangle mesh.

    Parameters
    ----------
    triangles : ndarray, shape (t, 3), int
    n_vertices : int

    Returns
    -------
    Subdivision

    Examples
    --------
    >>> s = subdivide(np.array([[0, 1, 2]]), 3)
    >>> s.edges.shape, s.triangles.shape
    ((3, 2), (4, 3))
    """
    t = np.asarray(triangles, dtype=np.int64)
    if t.ndim != 2 or t.shape[1] != 3 or (t.size and (t.min() < 0 or t.max() >= n_vertices)):
        raise ValueError(f"triangles must be (t, 3) indices below n_vertices={n_vertices}")
    e = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    key = np.sort(e, axis=1)
    uniq, inv = np.unique(key, axis=0, return_inverse=True)
    inv = inv.reshape(3, len(t)) + n_vertices
    m01, m12, m20 = inv
    a, b, c = t[:, 0], t[:, 1], t[:, 2]
    new = np.concatenate([
        np.stack([a, m01, m20], 1),
        np.stack([m01, b, m12], 1),
        np.stack([m20, m12, c], 1),
        np.stack([m01, m12, m20], 1),
    ])
    return Subdivision(n_vertices=int(n_vertices), edges=uniq.astype(np.int32), triangles=new.astype(np.int32))


def sh_basis(normals: np.ndarray) -> np.ndarray:
    """Real second-order spherical harmonics of unit normals.

    Parameters
    ----------
    normals : ndarray, shape (..., 3)

    Returns
    -------
    ndarray, shape (..., 9), float32
        Orthonormal on the sphere, in the order
        ``1, y, z, x, xy, yz, 3z^2 - 1, xz, x^2 - y^2`` (with their constants).
    """
    n = np.asarray(normals, dtype=np.float32)
    if n.shape[-1] != 3:
        raise ValueError(f"normals must end in an axis of 3, got shape {n.shape}")
    x, y, z = n[..., 0], n[..., 1], n[..., 2]
    return np.stack([
        np.full_like(x, _Y00),
        _C1 * y, _C1 * z, _C1 * x,
        _C2 * x * y, _C2 * y * z, _C3 * (3 * z * z - 1), _C2 * x * z, _C4 * (x * x - y * y),
    ], axis=-1)


def shade(albedo: np.ndarray, normals: np.ndarray, sh: np.ndarray) -> np.ndarray:
    """Lambertian colour ``albedo * (sh_basis(normals) @ sh)``.

    Parameters
    ----------
    albedo : ndarray, shape (..., 3)
    normals : ndarray, shape (..., 3)
        Unit normals in camera coordinates (zero normals shade to the DC term only).
    sh : ndarray, shape (9, 3)

    Returns
    -------
    ndarray, shape (..., 3), float32
    """
    sh = np.asarray(sh, dtype=np.float32)
    if sh.shape != (SH_COUNT, 3):
        raise ValueError(f"sh must have shape (9, 3), got {sh.shape}")
    return (np.asarray(albedo, dtype=np.float32) * (sh_basis(normals) @ sh)).astype(np.float32)


@dataclass(frozen=True)
class AlbedoLighting:
    """Result of :func:`estimate_albedo_lighting`.

    Attributes
    ----------
    albedo : ndarray, shape (size, size, 3), float32
        One albedo per texel (0 where never observed).
    sh : ndarray, shape (9, 3) or (f, 9, 3), float32
        Global lighting, or one per frame (``lighting="per_frame"``).
    observed : ndarray, shape (size, size), int32
        How many frames observed each texel.
    rms : float
        Root-mean-square residual over all observations (texture units).
    """

    albedo: np.ndarray
    sh: np.ndarray
    observed: np.ndarray
    rms: float


Observation = tuple[np.ndarray, np.ndarray, np.ndarray]


def _check_obs(obs, size_hint):
    tex, valid, nrm = obs
    tex = np.asarray(tex, dtype=np.float32)
    valid = np.asarray(valid, dtype=bool)
    nrm = np.asarray(nrm, dtype=np.float32)
    if tex.ndim != 3 or tex.shape[2] != 3 or valid.shape != tex.shape[:2] or nrm.shape != tex.shape:
        raise ValueError(
            f"each observation must be (texture (s, s, 3), valid (s, s), normals (s, s, 3)); got "
            f"{tex.shape}, {valid.shape}, {nrm.shape}")
    if size_hint is not None and tex.shape[:2] != size_hint:
        raise ValueError(f"texture size changed from {size_hint} to {tex.shape[:2]} between frames")
    return tex, valid, nrm


def _fix_scale(albedo: np.ndarray, sh: np.ndarray) -> None:
    """In place: make the DC shading term 1 per channel (sh (9, 3) or (f, 9, 3))."""
    dc = sh[..., 0, :] * _Y00
    k = dc.mean(axis=0) if sh.ndim == 3 else dc
    k = np.where(np.abs(k) > 1e-12, k, 1.0)
    sh /= k
    albedo *= k


def estimate_albedo_lighting(
    observations: Iterable[Observation] | Callable[[], Iterable[Observation]],
    *,
    lighting: str = "global",
    iterations: int = 20,
    passes: int = 3,
    ridge: float = 1e-7,
    total_frames: int | None = None,
    progress: Progress | None = None,
) -> AlbedoLighting:
    """Estimate a per-texel albedo and SH lighting by alternating least squares.

    Minimises ``sum_t sum_p valid * || T_t(p) - albedo(p) * (H(n_t(p)) @ sh_t) ||^2``
    (paper Eq. 9) with the albedo constant over time.

    Parameters
    ----------
    observations : iterable of (texture, valid, normals), or a callable returning one
        Per frame: the unwrapped texture ``(s, s, 3)``, its valid mask ``(s, s)``
        and the unit normals per texel in camera coordinates ``(s, s, 3)``.
        Streamed: only one frame is held at a time. For ``lighting="per_frame"``
        pass a callable (or a re-iterable sequence): it is iterated once per iteration.
    lighting : {"global", "per_frame"}, default "global"
        One lighting for the shot (a single pass; see the module docstring), or
        one per frame.
    iterations : int, default 20
        Largest number of ALS iterations on the accumulated statistics (cheap:
        no pass over the frames); stops earlier when the lighting has converged.
    passes : int, default 3
        For ``lighting="per_frame"``: passes over the frames after the global
        estimate (each: per-frame lighting given the albedo, then the albedo).
    ridge : float, default 1e-7
        Tikhonov weight on the lighting coefficients, relative to the mean
        diagonal of their normal equations (keeps near-static shots solvable).
    total_frames : int, optional
        Length of the stream, for progress reports only.
    progress : Progress, optional
        Updated per frame; raises ``Cancelled`` when cancelled.

    Returns
    -------
    AlbedoLighting
    """
    if lighting not in ("global", "per_frame"):
        raise ValueError(f"lighting must be 'global' or 'per_frame', got {lighting!r}")
    if int(iterations) < 1 or int(passes) < 1:
        raise ValueError(f"iterations and passes must be at least 1, got {iterations} and {passes}")
    progress = progress or null_progress()

    def source() -> Iterable[Observation]:
        return observations() if callable(observations) else observations

    if lighting == "per_frame" and not callable(observations) and iter(observations) is observations:
        raise ValueError("per-frame lighting needs several passes: pass a callable or a sequence, not an iterator")

    # ---- pass 1: per-texel normal-equation statistics, stored (coefficient, texel)
    # so that every update below is a contiguous row operation
    stats_progress = progress.sub(0.0, 0.5) if lighting == "per_frame" else progress
    size = None
    G = B = cnt = Hd = Id = tmp = None
    ssq = 0.0
    n_frames = 0
    for obs in source():
        tex, valid, nrm = _check_obs(obs, size)
        if size is None:
            size = tex.shape[:2]
            P = size[0] * size[1]
            G = np.zeros((len(_IU), P))
            B = np.zeros((3, SH_COUNT, P))
            cnt = np.zeros(P, dtype=np.int32)
            Hd = np.zeros((SH_COUNT, P))
            Id = np.zeros((3, P))
            tmp = np.empty(P)
        v = valid.ravel()
        Hd[:] = sh_basis(nrm.reshape(-1, 3)).T
        Hd[:, ~v] = 0.0  # unobserved texels contribute nothing
        Id[:] = tex.reshape(-1, 3).T
        Id[:, ~v] = 0.0
        for k, (i, j) in enumerate(zip(_IU, _JU)):
            np.multiply(Hd[i], Hd[j], out=tmp)
            G[k] += tmp
        for c in range(3):
            for k in range(SH_COUNT):
                np.multiply(Hd[k], Id[c], out=tmp)
                B[c, k] += tmp
        cnt += v
        ssq += float(np.sum(Id * Id))
        n_frames += 1
        stats_progress.update(_fraction(n_frames, total_frames), None, f"lighting statistics: frame {n_frames}")
    if size is None:
        raise ValueError("no observations: the texture stream was empty")
    seen = cnt > 0
    if not seen.any():
        raise ValueError("no valid texel in any observation")
    del Hd, Id, tmp

    Gs = np.ascontiguousarray(G[:, seen])  # (45, n)
    Bs = np.ascontiguousarray(B[:, :, seen])  # (3, 9, n)
    del G, B
    off2 = np.where(_IU == _JU, 1.0, 2.0)

    def quad(l):  # l^T G_p l for every texel
        return (l[_IU] * l[_JU] * off2) @ Gs

    albedo = np.zeros((3, Gs.shape[1]))
    sh = np.zeros((SH_COUNT, 3))
    sh[0] = 1.0 / _Y00
    eye = np.eye(SH_COUNT)
    for _ in range(int(iterations)):
        previous = sh.copy()
        for c in range(3):
            l = sh[:, c]
            albedo[c] = (l @ Bs[c]) / np.maximum(quad(l), 1e-12)
            A = (Gs @ (albedo[c] ** 2))[_PACK]
            rhs = Bs[c] @ albedo[c]
            sh[:, c] = np.linalg.solve(A + ridge * np.trace(A) / SH_COUNT * eye, rhs)
        if np.max(np.abs(sh - previous)) <= 1e-9 * np.max(np.abs(sh)):
            break
    res = ssq
    for c in range(3):  # final albedo for the final lighting, and the residual
        l = sh[:, c]
        q = quad(l)
        albedo[c] = (l @ Bs[c]) / np.maximum(q, 1e-12)
        res += float(np.sum(-2 * albedo[c] * (l @ Bs[c]) + albedo[c] ** 2 * q))
    albedo = albedo.T.copy()
    _fix_scale(albedo, sh)
    n_obs = int(cnt.sum()) * 3
    del Gs, Bs

    full = np.zeros((size[0] * size[1], 3))
    full[seen] = albedo
    if lighting == "per_frame":
        full, sh, res = _per_frame(source, full, size, int(passes), ridge, total_frames or n_frames,
                                   progress.sub(0.5, 1.0))

    return AlbedoLighting(
        albedo=full.reshape(size[0], size[1], 3).astype(np.float32),
        sh=sh.astype(np.float32),
        observed=cnt.reshape(size).astype(np.int32),
        rms=float(np.sqrt(max(res, 0.0) / max(n_obs, 1))),
    )


def _fraction(done: int, total: int | None) -> float:
    return min(done / total, 1.0) if total else 1.0 - 1.0 / (done + 1)


def _per_frame(source, albedo, size, iterations, ridge, n_frames, progress):
    """Passes over the frames: per-frame lighting given albedo, then albedo."""
    sh_frames = None
    res = 0.0
    for it in range(iterations):
        num = np.zeros_like(albedo)
        den = np.zeros_like(albedo)
        frames = []
        res = 0.0
        for t, obs in enumerate(source()):
            tex, valid, nrm = _check_obs(obs, size)
            idx = np.flatnonzero(valid)
            H = sh_basis(nrm.reshape(-1, 3)[idx]).astype(np.float64)
            I = tex.reshape(-1, 3)[idx].astype(np.float64)
            a = albedo[idx]
            l_t = np.zeros((SH_COUNT, 3))
            for c in range(3):
                Ha = H * a[:, c:c + 1]
                A = Ha.T @ Ha
                reg = ridge * max(np.trace(A), 1e-12) / SH_COUNT
                l_t[:, c] = np.linalg.solve(A + reg * np.eye(SH_COUNT), Ha.T @ I[:, c])
            s = H @ l_t
            num[idx] += I * s
            den[idx] += s * s
            res += float(np.sum((I - a * s) ** 2))
            frames.append(l_t)
            progress.update(it + min((t + 1) / n_frames, 1.0), iterations, f"per-frame lighting: pass {it + 1}")
        sh_frames = np.array(frames)
        seen = den > 1e-12
        albedo = np.where(seen, num / np.where(seen, den, 1.0), albedo)
    _fix_scale(albedo, sh_frames)
    return albedo, sh_frames, res
