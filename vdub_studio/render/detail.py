"""Detail transfer: what the Lambertian model misses, taken from the retrieved frames.

For every target frame ``i`` the detail ratio ``D_i = T_i / (albedo x shading_i)``
(:func:`~vdub_studio.render.mouth.detail_ratio`) holds the wrinkles, lip texture
and specular highlights that albedo and SH lighting do not explain. When the
output frame ``t`` shows the mouth of the retrieved target frame ``i(t)``, its
rendered colour is multiplied by ``D_i(t)``, smoothed over a 5-frame Gaussian
window of output time (docs/method.md section 6, paper 6.2).

The same holds for the geometry (docs/method.md section 5, "in geometry and in
appearance"): :func:`model_residual` is the part of a target frame's tracked
mesh that the actor's blendshape model does not reproduce from that frame's own
weights (the person-specific lip shape the 52 shapes miss), and
:func:`blend_residuals` smooths the residuals of the retrieved frames over the
same window, to be added to the synthesised mesh. :func:`keep_opening` takes
out of it what would change the inner-lip gap: the opening is what the
synthesis decided (the dubber's, with the closures enforced), the detail only
adds the shape.

A :class:`DetailBank` stores ``D_i`` for every frame of the shot, cropped to the
texels of the mouth region, as float16 in a memory-mapped file: random access
by the retrieval's indices without holding the shot in memory.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable, Iterable
from pathlib import Path

import numpy as np

from vdub_studio.core.performance import FaceTrack
from vdub_studio.core.progress import Progress, null_progress
from vdub_studio.render.mouth import detail_ratio, track_observations

__all__ = ["DetailBank", "gaussian_window", "retrieved_detail", "track_detail_bank", "model_residual",
           "blend_residuals", "keep_opening"]


class DetailBank:
    """Per-frame detail-ratio textures of a shot, in a crop of texture space, on disk.

    Use :meth:`build`; :meth:`get` returns the full ``(s, s, 3)`` texture (1
    outside the crop and for frames without a face).

    Attributes
    ----------
    size : int
        Texture side.
    crop : tuple of int
        ``(x0, y0, x1, y1)`` of the stored texels.
    present : ndarray, shape (f,), bool
        Frames whose detail was computed.
    """

    def __init__(self, path: Path, size: int, crop: tuple[int, int, int, int], present: np.ndarray,
                 *, owns_file: bool = False) -> None:
        self.path = Path(path)
        self.size = int(size)
        self.crop = tuple(int(c) for c in crop)
        self.present = np.asarray(present, dtype=bool)
        x0, y0, x1, y1 = self.crop
        self._data = np.memmap(self.path, dtype=np.float16, mode="r",
                               shape=(len(self.present), y1 - y0, x1 - x0, 3))
        self._owns = owns_file

    @classmethod
    def build(cls, observations: Iterable[tuple[int, np.ndarray, np.ndarray, np.ndarray]], *,
              n_frames: int, albedo: np.ndarray, sh: np.ndarray | Callable[[int], np.ndarray],
              region: np.ndarray, path: str | os.PathLike | None = None,
              progress: Progress | None = None) -> "DetailBank":
        """Compute and store the detail ratio of every observed frame.

        Parameters
        ----------
        observations : iterable of (index, texture, valid, normals)
            Unwrapped target frames with their index (see
            :func:`vdub_studio.render.mouth.track_observations`, ``with_index=True``).
        n_frames : int
            Frames in the shot.
        albedo : ndarray, shape (s, s, 3)
        sh : ndarray, shape (9, 3), or callable
            The lighting, or a function of the frame index returning it.
        region : ndarray, shape (s, s), bool
            Texels worth storing (the mouth region); the bank keeps their bounding box.
        path : path-like, optional
            File for the data (a temporary file, deleted with the bank, when omitted).
        progress : Progress, optional

        Returns
        -------
        DetailBank
        """
        progress = progress or null_progress()
        alb = np.asarray(albedo, np.float32)
        s = alb.shape[0]
        reg = np.asarray(region, bool)
        if reg.shape != (s, s):
            raise ValueError(f"region must have shape {(s, s)}, got {reg.shape}")
        rows = np.flatnonzero(reg.any(axis=1))
        cols = np.flatnonzero(reg.any(axis=0))
        if not rows.size:
            raise ValueError("the detail region is empty")
        crop = (int(cols[0]), int(rows[0]), int(cols[-1]) + 1, int(rows[-1]) + 1)
        x0, y0, x1, y1 = crop
        owns = path is None
        if owns:
            fd, name = tempfile.mkstemp(prefix="vdub-detail-", suffix=".f16")
            os.close(fd)
            path = Path(name)
        path = Path(path)
        mm = np.memmap(path, dtype=np.float16, mode="w+", shape=(int(n_frames), y1 - y0, x1 - x0, 3))
        mm[:] = 1.0
        present = np.zeros(int(n_frames), dtype=bool)
        get_sh = sh if callable(sh) else (lambda _t: sh)
        done = 0
        for t, tex, valid, nrm in observations:
            if not 0 <= t < n_frames:
                continue
            sl = np.s_[y0:y1, x0:x1]
            mm[t] = detail_ratio(tex[sl], valid[sl], alb[sl], nrm[sl], get_sh(t)).astype(np.float16)
            present[t] = True
            done += 1
            progress.update(min(done / max(n_frames, 1), 1.0), None, f"detail: frame {t + 1}")
        mm.flush()
        del mm
        return cls(path, s, crop, present, owns_file=owns)

    def get(self, i: int) -> np.ndarray:
        """The detail texture of frame ``i``, shape (s, s, 3) float32."""
        out = np.ones((self.size, self.size, 3), np.float32)
        if 0 <= i < len(self.present) and self.present[i]:
            x0, y0, x1, y1 = self.crop
            out[y0:y1, x0:x1] = self._data[i]
        return out

    def blend(self, indices: np.ndarray, weights: np.ndarray) -> np.ndarray:
        """Weighted mean of the detail of frames ``indices`` (frames without detail count as 1)."""
        idx = np.asarray(indices, dtype=np.int64)
        w = np.asarray(weights, dtype=np.float32)
        x0, y0, x1, y1 = self.crop
        acc = np.zeros((y1 - y0, x1 - x0, 3), np.float32)
        for i, wi in zip(idx, w):
            if 0 <= i < len(self.present) and self.present[i]:
                acc += wi * self._data[i].astype(np.float32)
            else:
                acc += wi
        out = np.ones((self.size, self.size, 3), np.float32)
        out[y0:y1, x0:x1] = acc / max(float(w.sum()), 1e-12)
        return out

    def close(self) -> None:
        """Release the mapping (and delete a temporary file)."""
        self._data = None
        if self._owns:
            try:
                self.path.unlink()
            except OSError:
                pass
            self._owns = False

    def __enter__(self) -> "DetailBank":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self) -> None:  # a temporary file must not outlive the bank
        try:
            self.close()
        except Exception:
            pass


def gaussian_window(radius: int = 2, sigma: float = 1.0) -> np.ndarray:
    """Normalised Gaussian weights for offsets ``-radius .. radius`` (5 taps by default)."""
    k = np.arange(-int(radius), int(radius) + 1, dtype=np.float64)
    w = np.exp(-0.5 * (k / float(sigma)) ** 2)
    return (w / w.sum()).astype(np.float32)


def retrieved_detail(bank: DetailBank, retrieved: np.ndarray, *, radius: int = 2,
                     sigma: float = 1.0) -> Callable[[int], np.ndarray]:
    """Detail per output frame: the retrieved frames' detail, smoothed over output time.

    Parameters
    ----------
    bank : DetailBank
        Detail of the target frames.
    retrieved : ndarray, shape (f,), int
        ``i(t)``: the target frame retrieved for output frame ``t`` (negative: none).
    radius, sigma : int, float
        The temporal Gaussian window (5 taps, sigma 1 frame by default).

    Returns
    -------
    callable
        ``t -> (s, s, 3)`` detail texture, for ``render_shot(detail=...)``.
    """
    r = np.asarray(retrieved, dtype=np.int64)
    w = gaussian_window(radius, sigma)

    def detail(t: int) -> np.ndarray:
        ts = np.clip(np.arange(t - radius, t + radius + 1), 0, len(r) - 1)
        return bank.blend(r[ts], w)

    return detail


def track_detail_bank(frames: Iterable[tuple[int, np.ndarray]], track: FaceTrack, appearance, *,
                      path: str | os.PathLike | None = None, progress: Progress | None = None) -> DetailBank:
    """Build the :class:`DetailBank` of a shot from its frames and capture.

    Parameters
    ----------
    frames : iterable of (index, rgb uint8)
    track : FaceTrack
    appearance : vdub_studio.render.shot.Appearance
    path : path-like, optional
    progress : Progress, optional

    Returns
    -------
    DetailBank
    """
    ts = appearance.texture_space
    region = ts.sample(appearance.mouth_weight) > 0
    return DetailBank.build(track_observations(frames, track, ts, with_index=True), n_frames=track.n_frames,
                            albedo=appearance.albedo, sh=appearance.lighting, region=region, path=path,
                            progress=progress)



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
