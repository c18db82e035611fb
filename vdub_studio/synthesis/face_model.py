"""Personalised linear blendshape model fitted to one person's captured video (docs/method.md section 2).

In the canonical face frame every valid frame is explained as
``X_t ~ n + sum_j beta_tj B_j``: ``n`` (468, 3) is the person's rest shape and
``B`` (52, 468, 3) holds their displacements per ARKit blendshape, so that weights
mean the same thing for actor and dubber and transfer between them (paper Eq. 2).

The fit is a ridge regression with an unpenalised intercept (``n``). Curves that
do not vary over the clip (MediaPipe's ``_neutral`` score is almost constant, so
it is collinear with the intercept; likewise shapes the person never uses) get a
zero shape: their mean effect is absorbed into ``n``. :attr:`FaceModel.support`
says how much each curve varied, i.e. how well its shape is determined.

The fit quality is the held-out R^2 of blocked cross-validation: the valid
frames are cut into contiguous folds in time (10 by default: 0.3 s blocks on a
3 s clip; not random frames, which would leak neighbouring near-duplicates into
training), each fold is predicted by a model fitted on the others (optionally
also leaving out ``guard`` frames on each side of the block), and
``R^2 = 1 - SSE / SST`` is pooled over folds and
coordinates (SST about the clip mean), separately for the 40 lip landmarks and
for all 468.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vdub_studio.core.arrays import readonly
from vdub_studio.core.errors import NoFaceError
from vdub_studio.core.face_geometry import LIP_INDICES, N_VERTICES, NOSE_TIP, mouth_width
from vdub_studio.core.performance import ARKIT_NAMES, MOUTH_NAMES, FaceTrack
from vdub_studio.core.progress import Progress, null_progress

MODEL_FORMAT = 1

#: A curve whose standard deviation over the clip is below this is treated as constant.
MIN_SUPPORT = 1e-3


@dataclass(frozen=True)
class FaceModel:
    """A person's linear blendshape model.

    Parameters
    ----------
    neutral : ndarray, shape (468, 3)
        Rest shape ``n`` in the canonical frame (cm): the face at all-zero weights.
    shapes : ndarray, shape (k, 468, 3)
        Displacement ``B_j`` per unit weight of curve ``names[j]``.
    names : tuple of str
        Curve names (the ARKit names of the track, 52 by default).
    support : ndarray, shape (k,)
        Standard deviation of each curve over the fitted frames. Shapes with
        support below :data:`MIN_SUPPORT` are zero (``dropped``).
    dropped : tuple of str
        Curves given a zero shape because they were (nearly) constant.
    r2_lips, r2_all : float
        Held-out R^2 of the lip landmarks and of all landmarks (NaN if no
        hold-out was run).
    ridge : float
        The ridge penalty used (per frame, see :func:`fit_face_model`).
    n_frames : int
        Number of frames fitted.
    """

    neutral: np.ndarray
    shapes: np.ndarray
    names: tuple[str, ...]
    support: np.ndarray
    dropped: tuple[str, ...]
    r2_lips: float
    r2_all: float
    ridge: float
    n_frames: int

    def __post_init__(self) -> None:
        object.__setattr__(self, "neutral", readonly(self.neutral, np.float64))
        object.__setattr__(self, "shapes", readonly(self.shapes, np.float64))
        object.__setattr__(self, "support", readonly(self.support, np.float64))
        object.__setattr__(self, "names", tuple(self.names))
        object.__setattr__(self, "dropped", tuple(self.dropped))
        if self.neutral.shape != (N_VERTICES, 3):
            raise ValueError(f"neutral must be (468, 3), got {self.neutral.shape}")
        if self.shapes.shape != (len(self.names), N_VERTICES, 3):
            raise ValueError(f"shapes must be ({len(self.names)}, 468, 3), got {self.shapes.shape}")

    def index(self, names: tuple[str, ...] | list[str]) -> np.ndarray:
        """Column indices of ``names`` (ValueError naming an unknown one)."""
        out = []
        for n in names:
            if n not in self.names:
                raise ValueError(f"unknown blendshape name {n!r}")
            out.append(self.names.index(n))
        return np.asarray(out, dtype=np.intp)

    @property
    def mouth_names(self) -> tuple[str, ...]:
        """The mouth set :data:`MOUTH_NAMES` (docs/method.md section 2) as present in the model."""
        return tuple(n for n in MOUTH_NAMES if n in self.names)

    @property
    def mouth_index(self) -> np.ndarray:
        """Column indices of the mouth set :data:`MOUTH_NAMES` present in the model."""
        return self.index(self.mouth_names)

    def save(self, path: str | Path) -> None:
        """Write the model to an ``.npz`` file (atomically)."""
        from vdub_studio.core.atomic import atomic_path

        meta = np.array([MODEL_FORMAT, self.r2_lips, self.r2_all, self.ridge, self.n_frames])
        with atomic_path(Path(path)) as tmp:
            with open(tmp, "wb") as fh:
                np.savez(fh, _meta=meta, names=np.array(self.names), dropped=np.array(self.dropped, dtype=str),
                         neutral=self.neutral, shapes=self.shapes, support=self.support)

    @classmethod
    def load(cls, path: str | Path) -> "FaceModel":
        """Read a model written by :meth:`save` (``ValueError`` if it is damaged or of another format)."""
        try:
            with np.load(Path(path), allow_pickle=False) as z:
                meta = z["_meta"]
                if int(meta[0]) != MODEL_FORMAT:
                    raise ValueError(f"{path}: face model format {int(meta[0])}, expected {MODEL_FORMAT}")
                return cls(neutral=z["neutral"], shapes=z["shapes"], names=tuple(str(n) for n in z["names"]),
                           support=z["support"], dropped=tuple(str(n) for n in z["dropped"]),
                           r2_lips=float(meta[1]), r2_all=float(meta[2]), ridge=float(meta[3]),
                           n_frames=int(meta[4]))
        except (ValueError, OSError):
            raise
        except Exception as exc:  # a truncated zip or a missing array: the file is damaged
            raise ValueError(f"{path} is damaged ({type(exc).__name__}: {exc})") from None


def _ridge_fit(beta: np.ndarray, x: np.ndarray, ridge: float, active: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ridge with an unpenalised intercept; inactive columns get zero coefficients."""
    k = beta.shape[1]
    mb = beta.mean(axis=0)
    mx = x.mean(axis=0)
    coef = np.zeros((k, x.shape[1]))
    a = beta[:, active] - mb[active]
    if a.shape[1]:
        gram = a.T @ a + ridge * len(beta) * np.eye(a.shape[1])
        coef[active] = np.linalg.solve(gram, a.T @ (x - mx))
    intercept = mx - mb @ coef
    return intercept, coef


def _folds(n: int, k: int) -> list[np.ndarray]:
    edges = np.linspace(0, n, k + 1).round().astype(int)
    return [np.arange(edges[i], edges[i + 1]) for i in range(k) if edges[i + 1] > edges[i]]


def fit_face_model(
    track: FaceTrack,
    *,
    ridge: float = 1e-4,
    holdout: int = 10,
    guard: int = 0,
    progress: Progress | None = None,
) -> FaceModel:
    """Fit a person's blendshape model to their captured frames.

    Parameters
    ----------
    track : FaceTrack
        The capture; its valid frames' ``canonical`` landmarks and
        ``blendshapes`` are used.
    ridge : float
        Ridge penalty per frame on the (centred) weights: the normal equations
        are ``(A^T A + ridge * f * I) B = A^T X``. Weights are in [0, 1], so
        1e-4 only restrains shapes whose curve varies by less than about 0.01.
    holdout : int
        Number of contiguous temporal folds for the held-out R^2 (0 or 1 skips
        it, and the R^2 fields are NaN). The returned model is fitted on all
        valid frames.
    guard : int
        Frames on each side of a test block also left out of its training set,
        so that temporally smoothed neighbours do not leak into the test.
    progress : Progress, optional

    Returns
    -------
    FaceModel

    Raises
    ------
    NoFaceError
        If the track has too few valid frames to fit a model.

    Examples
    --------
    >>> from vdub_studio.synthesis.face_model import synthesise_geometry
    >>> # model = fit_face_model(track); mesh = synthesise_geometry(model, track.blendshapes)
    """
    progress = progress or null_progress()
    if ridge < 0:
        raise ValueError(f"ridge must be >= 0, got {ridge}")
    if guard < 0:
        raise ValueError(f"guard must be >= 0, got {guard}")
    if track.canonical.shape[1:] != (N_VERTICES, 3):
        raise ValueError(f"track.canonical must be (f, 468, 3), got {track.canonical.shape}")
    valid = np.asarray(track.valid, bool) & np.isfinite(track.canonical).all(axis=(1, 2)) \
        & np.isfinite(track.blendshapes).all(axis=1)
    idx = np.flatnonzero(valid)
    k = track.blendshapes.shape[1]
    if len(idx) < 10:
        raise NoFaceError(f"only {len(idx)} usable face frames in the track; at least 10 are needed to fit a face model")
    beta = track.blendshapes[idx].astype(np.float64)
    x = track.canonical[idx].reshape(len(idx), -1).astype(np.float64)
    support = beta.std(axis=0)
    active = support >= MIN_SUPPORT
    names = tuple(track.blendshape_names)

    lip_cols = (np.asarray(LIP_INDICES)[:, None] * 3 + np.arange(3)).ravel()
    r2_lips = r2_all = float("nan")
    folds = _folds(len(idx), holdout) if holdout >= 2 else []
    if len(folds) >= 2:
        pred = np.empty_like(x)
        for i, test in enumerate(folds):
            progress.update(i, len(folds) + 1, "fitting face model (hold-out)")
            # Guard band: frames next to the test block are near-duplicates of it
            # (temporal filtering), so they are left out of training too.
            far = (np.arange(len(idx)) < test[0] - guard) | (np.arange(len(idx)) > test[-1] + guard)
            train = np.flatnonzero(far)
            act = active & (beta[train].std(axis=0) >= MIN_SUPPORT)
            icpt, coef = _ridge_fit(beta[train], x[train], ridge, act)
            pred[test] = icpt + beta[test] @ coef
        covered = np.concatenate(folds)
        resid = (x - pred)[covered]
        # SST about the mean over the clip: the fraction of the landmarks' variance explained.
        dev = x[covered] - x[covered].mean(axis=0)
        r2_all = float(1.0 - (resid ** 2).sum() / max((dev ** 2).sum(), 1e-30))
        r2_lips = float(1.0 - (resid[:, lip_cols] ** 2).sum() / max((dev[:, lip_cols] ** 2).sum(), 1e-30))
    progress.update(len(folds), len(folds) + 1, "fitting face model")
    icpt, coef = _ridge_fit(beta, x, ridge, active)
    progress.update(1.0, None)
    return FaceModel(
        neutral=icpt.reshape(N_VERTICES, 3),
        shapes=coef.reshape(k, N_VERTICES, 3),
        names=names,
        support=support,
        dropped=tuple(n for n, a in zip(names, active) if not a),
        r2_lips=r2_lips,
        r2_all=r2_all,
        ridge=float(ridge),
        n_frames=int(len(idx)),
    )


def synthesise_geometry(model: FaceModel, beta: np.ndarray) -> np.ndarray:
    """The model's mesh for each weight vector: ``n + sum_j beta_j B_j``.

    Parameters
    ----------
    model : FaceModel
    beta : ndarray, shape (f, k) or (k,)
        Weights in the model's :attr:`~FaceModel.names` order.

    Returns
    -------
    ndarray, shape (f, 468, 3) (or (468, 3) for a single weight vector)
    """
    b = np.asarray(beta, dtype=np.float64)
    single = b.ndim == 1
    b = np.atleast_2d(b)
    if b.ndim != 2 or b.shape[1] != len(model.names):
        raise ValueError(f"beta must have {len(model.names)} columns, got shape {np.shape(beta)}")
    out = model.neutral + np.tensordot(b, model.shapes, axes=(1, 0))
    return out[0] if single else out


def mouth_mask(model: FaceModel, *, mouth: tuple[str, ...] = MOUTH_NAMES, nose_sigma: float = 0.15) -> np.ndarray:
    """Per-vertex mouth mask in [0, 1] (paper 4.2, docs/method.md section 2).

    Each vertex gets ``s_v = sum_{j in mouth} ||B_j[v]||``; the mask is
    ``clip(s_v / median_v(s_v), 0, 1)``: 0 where the mouth shapes do not move the
    vertex, 1 from the median displacement over all vertices upward. It is then
    extended to the nose tip: ``max(mask, exp(-d^2 / (2 sigma^2)))`` with ``d``
    the distance to the nearer of the nose-tip landmarks 1 and 4 in the rest
    shape and ``sigma = nose_sigma * mouth width``.

    Parameters
    ----------
    model : FaceModel
    mouth : tuple of str
        The mouth set (names absent from the model are ignored).
    nose_sigma : float
        Radius of the nose-tip extension as a fraction of the mouth width.

    Returns
    -------
    ndarray, shape (468,), float, in [0, 1]
    """
    idx = model.index([n for n in mouth if n in model.names])
    s = np.linalg.norm(model.shapes[idx], axis=-1).sum(axis=0) if len(idx) else np.zeros(N_VERTICES)
    med = float(np.median(s))
    mask = np.clip(s / med, 0.0, 1.0) if med > 0 else (s > 0).astype(np.float64)
    n = model.neutral
    width = mouth_width(n)
    sigma = max(nose_sigma * width, 1e-9)
    d = np.min([np.linalg.norm(n - n[i], axis=1) for i in NOSE_TIP], axis=0)
    mask = np.maximum(mask, np.exp(-0.5 * (d / sigma) ** 2))
    return np.clip(mask, 0.0, 1.0)


__all__ = ["FaceModel", "fit_face_model", "synthesise_geometry", "mouth_mask", "ARKIT_NAMES", "MIN_SUPPORT"]
