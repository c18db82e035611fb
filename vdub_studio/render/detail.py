"""Detail transfer: what the Lambertian model misses, taken from the retrieved frames.

For every target frame ``i`` the detail ratio ``D_i = T_i / (albedo x shading_i)``
(:func:`~vdub_studio.render.mouth.detail_ratio`) holds the wrinkles, lip texture
and specular highlights that albedo and SH lighting do not explain. When the
output frame ``t`` shows the mouth of the retrieved target frame ``i(t)``, its
rendered colour is multiplied by ``D_i(t)``, smoothed over a Gaussian window of
output time (:func:`detail_taps`, :func:`blend_details`; docs/method.md section 6,
paper 6.2).

The same holds for the geometry (docs/method.md section 5, "in geometry and in
appearance"): :func:`model_residual` is the part of a target frame's tracked
mesh that the actor's blendshape model does not reproduce from that frame's own
weights (the person-specific lip shape the 52 shapes miss), and
:func:`blend_residuals` smooths the residuals of the retrieved frames over the
same window, to be added to the synthesised mesh. :func:`keep_opening` takes
out of it what would change the inner-lip gap: the opening is what the
synthesis decided (the dubber's, with the closures enforced), the detail only
adds the shape.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from vdub_studio.render import _fill_jit

#: Blend with the compiled kernel of :mod:`vdub_studio.render._fill_jit` when numba is there (the same values).
USE_JIT = True

__all__ = ["detail_taps", "window_indices", "blend_details", "model_residual", "blend_residuals", "keep_opening"]


def detail_taps(window: int) -> tuple[np.ndarray, np.ndarray]:
    """The detail window: frame offsets ``-w//2 .. w//2`` and their normalised Gaussian weights.

    The one temporal kernel of the detail transfer (appearance and geometry
    alike): ``window`` taps with sigma ``window / 4`` (1.25 frames for the default 5).
    At the ends of the shot the taps that fall outside are dropped and the others
    renormalised (:func:`window_indices`, :func:`blend_details`), not clamped
    onto the first or last frame.

    Examples
    --------
    >>> k, w = detail_taps(5)
    >>> k.tolist(), round(float(w.sum()), 6), bool(w[2] > w[1] > w[0])
    ([-2, -1, 0, 1, 2], 1.0, True)
    """
    w = max(int(window), 1)
    half = w // 2
    k = np.arange(-half, half + 1)
    wt = np.exp(-0.5 * (k / max(w / 4.0, 0.5)) ** 2)
    return k, wt / wt.sum()


def window_indices(retrieved: np.ndarray, t: int, taps: np.ndarray) -> tuple[int, ...]:
    """The retrieved frames ``i(t + k)`` over the window's offsets ``taps`` (-1 outside the shot).

    Examples
    --------
    >>> window_indices(np.array([4, 4, 7]), 0, np.array([-1, 0, 1]))
    (-1, 4, 4)
    """
    idx = np.asarray(retrieved)
    n = len(idx)
    return tuple(int(idx[t + int(k)]) if 0 <= t + int(k) < n else -1 for k in taps)


def blend_details(details: Iterable[np.ndarray | None], weights: Iterable[float], *, size: int,
                  box: tuple[int, int, int, int]) -> np.ndarray | None:
    """The smoothed detail texture: the weighted mean of the details that exist, 1 outside ``box``.

    Parameters
    ----------
    details : iterable of ndarray (y1 - y0, x1 - x0, 3) or None
        The detail ratio of each retrieved frame of the window, in the texel
        ``box`` (None: that frame has none, it drops out).
    weights : iterable of float
        :func:`detail_taps` weights.
    size : int
        Texture side.
    box : (x0, y0, x1, y1)
        The texels the render reads (:func:`~vdub_studio.render.mouth.texel_box`).

    Returns
    -------
    ndarray, shape (size, size, 3), float32, or None when no frame has detail
    """
    have = [(d, w) for d, w in zip(details, weights) if d is not None]
    if not have:
        return None
    x0, y0, x1, y1 = box
    out = np.ones((size, size, 3), np.float32)  # 1 outside the box: texels the render never reads
    wsum = 0.0
    for _, w in have:
        wsum += w
    # (NumPy sums float32 boxes in float64 when the weights are float64 scalars, as detail_taps gives them)
    if _fill_jit.HAVE_NUMBA and USE_JIT and all(np.asarray(d).dtype == np.float32 and isinstance(w, np.float64)
                                                 for d, w in have):
        # the same float64 sums in the same order, texel by texel (no float64 temporaries)
        out[y0:y1, x0:x1] = _fill_jit.weighted_mean([d for d, _ in have], [float(w) for _, w in have], wsum)
        return out
    acc = None
    for d, w in have:
        acc = w * d if acc is None else acc + w * d
    out[y0:y1, x0:x1] = acc / wsum
    return out


def model_residual(canonical: np.ndarray, weights: np.ndarray, model) -> np.ndarray:
    """What the face model does not explain of tracked meshes: ``X - (n + sum_j w_j B_j)``.

    Parameters
    ----------
    canonical : ndarray, shape (f, 468, 3) or (468, 3)
        Tracked canonical-frame meshes (cm), e.g. ``track.canonical[j]``.
    weights : ndarray, shape (f, k) or (k,)
        Their own blendshape weights in the model's ``names`` order
        (``track.weights(model.names)[j]``).
    model : FaceModel
        The person's model (:func:`~vdub_studio.synthesis.face_model.fit_face_model`).

    Returns
    -------
    ndarray, same shape as ``canonical`` (468 vertices), float32
        Adding it to the model's mesh for the same weights gives back the
        tracked mesh.

    Examples
    --------
    >>> from vdub_studio.synthesis.face_model import FaceModel
    >>> m = FaceModel(neutral=np.zeros((468, 3)), shapes=np.ones((1, 468, 3)), names=("a",),
    ...               support=np.ones(1), dropped=(), r2_lips=1.0, r2_all=1.0, ridge=0.0, n_frames=1)
    >>> float(model_residual(np.full((468, 3), 3.0), np.array([2.0]), m)[0, 0])
    1.0
    """
    from vdub_studio.synthesis.face_model import synthesise_geometry

    nv = len(model.neutral)
    x = np.asarray(canonical, np.float64)
    if x.ndim not in (2, 3) or x.shape[-1] != 3 or x.shape[-2] < nv:
        raise ValueError(f"canonical must have shape (f, {nv}, 3) or ({nv}, 3), got {x.shape}")
    x = x[..., :nv, :]
    w = np.asarray(weights, np.float64)
    if w.shape[-1] != len(model.names) or w.ndim != x.ndim - 1 or (w.ndim == 2 and len(w) != len(x)):
        raise ValueError(f"weights must have shape {x.shape[:-2] + (len(model.names),)}, got {w.shape}")
    return (x - synthesise_geometry(model, w)).astype(np.float32)


def blend_residuals(residuals: Iterable[np.ndarray | None], weights: Iterable[float]) -> np.ndarray | None:
    """Weighted mean of the residuals that exist (None: that frame has none); None when none exists.

    Examples
    --------
    >>> a = np.ones((2, 3), np.float32)
    >>> float(blend_residuals([a, None, 3 * a], [1.0, 5.0, 1.0])[0, 0])
    2.0
    >>> blend_residuals([None], [1.0]) is None
    True
    """
    acc, total = None, 0.0
    for r, w in zip(residuals, weights):
        if r is None or not w > 0:
            continue
        acc = float(w) * np.asarray(r, np.float32) if acc is None else acc + float(w) * np.asarray(r, np.float32)
        total += float(w)
    return None if acc is None else (acc / total).astype(np.float32)


def keep_opening(residual: np.ndarray) -> np.ndarray:
    """A geometric residual without the part that would change the inner-lip gap.

    The gap (:func:`~vdub_studio.core.face_geometry.inner_lip_gap`, before the
    division by the mouth width) is linear in the vertices
    (:func:`~vdub_studio.core.face_geometry.gap_operator` ``G``); the residual is
    projected onto ``<G, r> = 0``, the smallest change that leaves the gap of
    any mesh it is added to as it was. Only the vertices of the gap pairs move.

    Parameters
    ----------
    residual : ndarray, shape (468, 3)

    Returns
    -------
    ndarray, shape (468, 3), float32

    Examples
    --------
    >>> from vdub_studio.core.face_geometry import gap_operator
    >>> r = keep_opening(np.random.default_rng(0).normal(size=(468, 3)))
    >>> abs(float((gap_operator(468) * r).sum())) < 1e-6
    True
    """
    from vdub_studio.core.face_geometry import gap_operator

    r = np.asarray(residual, np.float64)
    if r.ndim != 2 or r.shape[1] != 3:
        raise ValueError(f"residual must have shape (v, 3), got {r.shape}")
    g = gap_operator(len(r))
    return (r - g * (float((g * r).sum()) / float((g * g).sum()))).astype(np.float32)
