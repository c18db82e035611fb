"""Lip-event enforcement on the synthesised mesh (paper 6.1, Fig. 6; docs/method.md section 4).

Inside every bilabial interval the synthesised mouth must be *closed*, measured
on the mesh ``n + B beta`` (plus a corrective displacement, see below): the
inner-lip gap of :func:`~vdub_studio.core.face_geometry.inner_lip_gap` is at most
``CLOSED_RATIO`` (2 %) of the mouth width
(:func:`~vdub_studio.core.face_geometry.is_closed`, the predicate the detector
and the quality metric use too). Zeroed weight names alone prove nothing.

The gap is linear in the weights (``gap = <G, n> + sum_j beta_j <G, B_j>`` with
``G`` from :func:`~vdub_studio.core.face_geometry.gap_operator`), so closing one
frame is a small bounded least-squares problem over the mouth weights,
``min ||x - x0||^2 + lambda (gap(x) - target)^2`` with ``0 <= x <= 1`` and a
large ``lambda`` (``scipy.optimize.lsq_linear``): the smallest change of the
transferred weights that brings the lips together. Frames already closed are
left alone.

When the person's 52 shapes cannot close the lips within [0, 1] (for example a
rest shape with parted lips and no shape that closes them), a *closure
corrective* is added: one displacement field ``C`` (468, 3), solved once per
model, with ``<G, C> = -1`` cm, scaled per frame by exactly what is still
missing. ``C`` extrapolates the person's own lip-opening shapes backwards
(``-sum_j a_j B_j`` with ``a_j`` their opening effect), so it moves the same
vertices in the same way as the person's jaw and lips; if no shape opens the
lips, a smooth vertical field around the lips is used instead.

Labiodental events (/f v/) bring the lower inner lip up to just below the upper
inner lip (a gap of ``labiodental_ratio`` of the mouth width, where the upper
teeth rest on the lower lip), with ``mouthRollLower`` and ``mouthUpperUp*`` held
at least at :data:`LABIODENTAL_ROLL` and :data:`LABIODENTAL_UPPER_UP` (lower lip
tucked, upper teeth shown). Rounding events are not
enforced here.

Each event enters and leaves with a Gaussian ramp: its frames get the event's
strength, and a frame ``d`` frames outside gets ``strength * exp(-d^2 / (2
sigma^2))`` with ``sigma = window_frames / 3``, zero beyond ``window_frames``.
The final weights are ``x0 + w (x* - x0)`` where ``x*`` is the frame's solution.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from scipy.optimize import lsq_linear

from vdub_studio.core.arrays import readonly
from vdub_studio.core.events import EventKind, LipEvent
from vdub_studio.core.face_geometry import (
    CLOSED_RATIO, LOWER_LIP, MOUTH_CORNERS, UPPER_LIP, gap_operator, is_closed, mouth_width,
)
from vdub_studio.core.progress import Progress, null_progress
from vdub_studio.synthesis.face_model import FaceModel

#: Labiodental target gap as a fraction of the mouth width.
LABIODENTAL_RATIO = 0.03
#: Least ``mouthRollLower`` (lower lip tucked under the teeth) and ``mouthUpperUp*``
#: (upper teeth shown) inside labiodental events.
LABIODENTAL_ROLL = 0.3
LABIODENTAL_UPPER_UP = 0.15

_ENFORCED = {EventKind.BILABIAL: 2, EventKind.LABIODENTAL: 1}


@dataclass(frozen=True)
class EnforcementResult:
    """Result of :func:`enforce_events`.

    Attributes
    ----------
    beta : ndarray, shape (f, k)
        Final weights.
    gap : ndarray, shape (f,)
        Inner-lip gap / mouth width measured on the final mesh (weights plus
        corrective), every frame.
    enforced : ndarray of bool, shape (f,)
        Frames inside an enforced event (bilabial or labiodental).
    kind : tuple of str, length f
        The event kind enforced at each frame (``""`` where none).
    weight : ndarray, shape (f,)
        The blend weight (event strength with the Gaussian ramps).
    corrective_shape : ndarray (468, 3) or None
        The closure corrective field, when any frame needed it.
    corrective_amount : ndarray, shape (f,)
        Its amount per frame (cm of gap closed); zeros when unused.
    """

    beta: np.ndarray
    gap: np.ndarray
    enforced: np.ndarray
    kind: tuple[str, ...]
    weight: np.ndarray
    corrective_shape: np.ndarray | None
    corrective_amount: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "beta", readonly(self.beta, np.float64))
        object.__setattr__(self, "gap", readonly(self.gap, np.float64))
        object.__setattr__(self, "weight", readonly(self.weight, np.float64))
        object.__setattr__(self, "enforced", readonly(self.enforced, bool))
        object.__setattr__(self, "corrective_shape", readonly(self.corrective_shape, np.float64))
        object.__setattr__(self, "corrective_amount", readonly(self.corrective_amount, np.float64))

    @property
    def closed(self) -> np.ndarray:
        """Frames whose final mesh is closed (:func:`~vdub_studio.core.face_geometry.is_closed`)."""
        return is_closed(self.gap)

    @property
    def uses_corrective(self) -> bool:
        """Whether the weights alone could not satisfy some frame."""
        return self.corrective_shape is not None and bool(np.any(self.corrective_amount != 0))

    def corrective_displacements(self, frames: slice | np.ndarray | None = None) -> np.ndarray | None:
        """Per-frame corrective displacements, shape (f, 468, 3), or None when unused."""
        if not self.uses_corrective:
            return None
        amt = self.corrective_amount if frames is None else self.corrective_amount[frames]
        return amt[:, None, None] * self.corrective_shape


def event_frames(event: LipEvent, fps: float, n_frames: int) -> np.ndarray:
    """Target frames of an event: those whose centre ``(t + 0.5) / fps`` lies in
    ``[start, end)``; an event shorter than a frame gets the frame containing its
    midpoint. Clipped to the timeline (possibly empty)."""
    first = int(np.ceil(event.start * fps - 0.5 - 1e-9))
    stop = int(np.ceil(event.end * fps - 0.5 - 1e-9))
    if stop <= first:
        first = int(np.floor(0.5 * (event.start + event.end) * fps))
        stop = first + 1
    return np.arange(max(first, 0), min(stop, n_frames))


def closure_corrective(model: FaceModel) -> np.ndarray:
    """The closure corrective field ``C`` (468, 3) of a model, with ``<G, C> = -1`` cm.

    See the module docstring. Depends on the model only.
    """
    G = gap_operator(model.neutral.shape[0])
    mi = model.mouth_index
    g = np.tensordot(model.shapes[mi], G, axes=([1, 2], [0, 1])) if len(mi) else np.zeros(0)
    a = np.maximum(g, 0.0)
    eff = float((a * g).sum())
    if eff > 1e-6:
        return -np.tensordot(a, model.shapes[mi], axes=(0, 0)) / eff
    n = model.neutral
    width = mouth_width(n)
    lips = np.array(UPPER_LIP + LOWER_LIP)
    side = np.array([1.0] * len(UPPER_LIP) + [-1.0] * len(LOWER_LIP))
    d = np.linalg.norm(n[:, None, :] - n[lips][None], axis=-1)
    near = np.argmin(d, axis=1)
    fall = np.exp(-0.5 * (d[np.arange(len(n)), near] / max(0.15 * width, 1e-9)) ** 2)
    c = np.zeros_like(n)
    c[:, 1] = -0.5 * side[near] * fall
    return c / -float((G * c).sum())


def _ramp(n: int, frames: np.ndarray, strength: float, window: int, first: int = 0) -> np.ndarray:
    """Blend weights of one event over the frames ``first .. first + n - 1``."""
    w = np.zeros(n)
    if len(frames) == 0:
        return w
    lo, hi = int(frames[0]), int(frames[-1])
    t = np.arange(first, first + n)
    d = np.maximum(lo - t, t - hi)
    w[d <= 0] = strength
    if window > 0:
        sigma = window / 3.0
        ramp = (d > 0) & (d <= window)
        w[ramp] = strength * np.exp(-0.5 * (d[ramp] / sigma) ** 2)
    return w


def enforce_events(
    model: FaceModel,
    beta: np.ndarray,
    events: Iterable[LipEvent],
    *,
    fps: float,
    window_frames: int = 3,
    closure_target: float = 0.0,
    labiodental_ratio: float = LABIODENTAL_RATIO,
    first_frame: int = 0,
    progress: Progress | None = None,
) -> EnforcementResult:
    """Close the synthesised mouth inside bilabial events and place the lower lip for labiodentals.

    Parameters
    ----------
    model : FaceModel
        The actor's model; ``beta`` columns follow ``model.names``.
    beta : ndarray, shape (f, k)
        Weights to enforce (the transfer's final curves). Rows holding NaN
        (frames without a face) are passed through, with a NaN gap.
    events : iterable of LipEvent
        Events on the target timeline (seconds).
    fps : float
        Target frame rate.
    window_frames : int
        Length of the Gaussian ramps in and out, in frames (0: none).
    closure_target : float
        Gap / mouth width that closing frames aim at (must be below
        :data:`~vdub_studio.core.face_geometry.CLOSED_RATIO`).
    labiodental_ratio : float
        Gap / mouth width for labiodental frames.
    first_frame : int
        Target frame of ``beta[0]``. A frame's result depends only on its own
        weights and the events within ``window_frames`` of it, so after an edit
        a window ``beta[a:b]`` can be re-solved alone with ``first_frame=a``
        and gives the same frames as a full run.
    progress : Progress, optional

    Returns
    -------
    EnforcementResult
    """
    progress = progress or null_progress()
    b0 = np.asarray(beta, dtype=np.float64)
    if b0.ndim != 2 or b0.shape[1] != len(model.names):
        raise ValueError(f"beta must have shape (f, {len(model.names)}), got {np.shape(beta)}")
    if fps <= 0:
        raise ValueError(f"fps must be positive, got {fps}")
    if window_frames < 0:
        raise ValueError(f"window_frames must be >= 0, got {window_frames}")
    if first_frame < 0:
        raise ValueError(f"first_frame must be >= 0, got {first_frame}")
    if not closure_target < CLOSED_RATIO:
        raise ValueError(f"closure_target must be below {CLOSED_RATIO}, got {closure_target}")
    f = len(b0)

    # Per-frame blend weight and kind (bilabial wins ties).
    weight = np.zeros(f)
    prio = np.zeros(f, dtype=np.int8)
    enforced = np.zeros(f, bool)
    for e in events:
        if e.kind not in _ENFORCED or e.strength <= 0:
            continue
        fr = event_frames(e, fps, first_frame + f + window_frames)
        fr = fr[fr >= first_frame - window_frames]
        if len(fr) == 0:
            continue
        w = _ramp(f, fr, e.strength, window_frames, first_frame)
        p = _ENFORCED[e.kind]
        take = (w > weight) | ((w == weight) & (w > 0) & (p > prio))
        weight = np.where(take, w, weight)
        prio = np.where(take, p, prio)
        local = fr - first_frame
        enforced[local[(local >= 0) & (local < f)]] = True

    G = gap_operator(model.neutral.shape[0])
    g_n = float((G * model.neutral).sum())
    g_all = np.tensordot(model.shapes, G, axes=([1, 2], [0, 1]))       # gap per unit weight, (k,)
    c0, c1 = MOUTH_CORNERS
    corner_n = model.neutral[[c0, c1]]
    corner_b = model.shapes[:, [c0, c1]]                                # (k, 2, 3)
    mi = model.mouth_index
    names = model.names
    roll = [names.index(n) for n in ("mouthRollLower",) if n in names]
    upper_up = [names.index(n) for n in ("mouthUpperUpLeft", "mouthUpperUpRight") if n in names]

    def width_of(b: np.ndarray, extra: np.ndarray | None = None) -> np.ndarray:
        c = corner_n + np.tensordot(b, corner_b, axes=(1, 0))
        if extra is not None:
            c = c + extra
        return np.linalg.norm(c[..., 1, :] - c[..., 0, :], axis=-1)

    C = None
    Cg = 0.0
    corner_c = None
    out = b0.copy()
    amount = np.zeros(f)
    todo = np.flatnonzero((weight > 0) & np.isfinite(b0).all(axis=1))
    m = len(mi)
    for done, t in enumerate(todo):
        if done % 50 == 0:
            progress.update(done, len(todo), "enforcing lip events")
        x0 = b0[t, mi]
        rest = b0[t].copy()
        rest[mi] = 0.0
        g_const = g_n + float(rest @ g_all)
        gm = g_all[mi]
        width = float(width_of(b0[t][None])[0])
        gap = g_const + float(x0 @ gm)
        lower = np.zeros(m)
        rows_a, rows_b = [np.eye(m)], [x0]
        if prio[t] == _ENFORCED[EventKind.BILABIAL]:
            target = closure_target * width
            if gap <= target:
                continue
        else:
            target = labiodental_ratio * width
            for idx, goal in ((roll, LABIODENTAL_ROLL), (upper_up, LABIODENTAL_UPPER_UP)):
                for j in idx:
                    lower[mi == j] = goal
        scale = 1e3 / max(float(np.abs(gm).max()) if m else 0.0, 1e-6)
        rows_a.append(scale * gm[None])
        rows_b.append(np.array([scale * (target - g_const)]))
        x = x0
        if m:
            sol = lsq_linear(np.vstack(rows_a), np.concatenate(rows_b), bounds=(lower, np.ones(m)), method="bvls")
            x = np.clip(sol.x, 0.0, 1.0)
        new = b0[t].copy()
        new[mi] = x
        gap_new = g_const + float(x @ gm)
        alpha = 0.0
        tol = 0.25 * (CLOSED_RATIO - closure_target) * width
        if gap_new - target > tol:
            if C is None:
                C = closure_corrective(model)
                Cg = float((G * C).sum())
                corner_c = C[[c0, c1]]
            alpha = (gap_new - target) / -Cg
        w = weight[t]
        out[t] = b0[t] + w * (new - b0[t])
        amount[t] = w * alpha
    progress.update(1.0, None, "enforcing lip events")

    gap_cm = g_n + out @ g_all + (amount * Cg if C is not None else 0.0)
    extra = None if C is None else amount[:, None, None] * corner_c[None]
    gap = gap_cm / np.maximum(width_of(out, extra), 1e-9)
    kind = tuple({2: EventKind.BILABIAL.value, 1: EventKind.LABIODENTAL.value}.get(int(p), "") if w > 0 else ""
                 for p, w in zip(prio, weight))
    return EnforcementResult(beta=out, gap=gap, enforced=enforced, kind=kind, weight=weight,
                             corrective_shape=C, corrective_amount=amount)
