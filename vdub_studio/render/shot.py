"""The actor's appearance for a shot: albedo and lighting, estimated once from its frames.

:func:`estimate_appearance` runs the albedo/lighting estimation over the target
frames (streamed; by default every second frame is enough). Frames are then
rendered by :class:`~vdub_studio.pipeline.appearance.ShotRenderer` through the
per-frame functions of this layer (:func:`~vdub_studio.render.mouth.render_mouth_patch`
behind an injected frame source): the export, the preview and the tests draw
with the same code.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np

from vdub_studio.core.performance import FaceTrack
from vdub_studio.core.progress import Progress, null_progress
from vdub_studio.render.lighting import estimate_albedo_lighting
from vdub_studio.render.mouth import default_mouth_weight, track_observations
from vdub_studio.render.texture import TextureSpace

__all__ = ["Appearance", "estimate_appearance"]


@dataclass(frozen=True)
class Appearance:
    """The actor's appearance model for one shot.

    Attributes
    ----------
    texture_space : TextureSpace
    albedo : ndarray, shape (s, s, 3), float32
    sh : ndarray, shape (9, 3) or (f, 9, 3), float32
        Global lighting, or one per frame.
    mouth_weight : ndarray, shape (468,), float32
        Per-vertex weight of the region that is replaced.
    rms : float
        Residual of the Lambertian fit (texture units).
    """

    texture_space: TextureSpace
    albedo: np.ndarray
    sh: np.ndarray
    mouth_weight: np.ndarray
    rms: float

    def lighting(self, t: int) -> np.ndarray:
        """The SH coefficients (9, 3) of frame ``t``."""
        if self.sh.ndim == 2:
            return self.sh
        return self.sh[min(max(int(t), 0), len(self.sh) - 1)]


def estimate_appearance(
    frames: Callable[[], Iterable[tuple[int, np.ndarray]]],
    track: FaceTrack,
    *,
    uv: np.ndarray,
    triangles: np.ndarray,
    rest_vertices: np.ndarray,
    mouth_weight: np.ndarray | None = None,
    size: int = 256,
    frame_step: int = 2,
    lighting: str = "global",
    progress: Progress | None = None,
) -> Appearance:
    """Estimate albedo and lighting of the target actor from the shot.

    Parameters
    ----------
    frames : callable
        Returns a fresh iterator of ``(index, rgb uint8)`` target frames (for
        example ``lambda: iter_frames(path)``); called once (``global``) or once
        per pass (``per_frame``).
    track : FaceTrack
        The target's capture.
    uv, triangles, rest_vertices : ndarray
        The canonical mesh (468 UVs, triangles, rest positions in cm).
    mouth_weight : ndarray, shape (468,), optional
        The face model's mouth mask; :func:`default_mouth_weight` when omitted.
    size : int, default 256
        Texture side.
    frame_step : int, default 2
        Use every ``frame_step``-th frame for the estimate.
    lighting : {"global", "per_frame"}
        See :func:`~vdub_studio.render.lighting.estimate_albedo_lighting`.
    progress : Progress, optional

    Returns
    -------
    Appearance
    """
    if int(frame_step) < 1:
        raise ValueError(f"frame_step must be at least 1, got {frame_step}")
    ts = TextureSpace.build(uv, triangles, size=size)
    step = int(frame_step) if lighting == "global" else 1

    seen: list[int] = []

    def observations():
        seen.clear()
        for t, tex, valid, nrm in track_observations(itertools.islice(frames(), 0, None, step), track, ts,
                                                     with_index=True):
            seen.append(t)
            yield tex, valid, nrm

    n = max(int(np.count_nonzero(track.valid[::step])), 1)
    res = estimate_albedo_lighting(observations, lighting=lighting, total_frames=n, progress=progress)
    sh = res.sh
    if lighting == "per_frame":
        # one lighting per observed frame -> one per shot frame (the nearest observed one)
        used = np.asarray(seen)
        t_all = np.arange(track.n_frames)
        right = np.clip(np.searchsorted(used, t_all), 0, len(used) - 1)
        left = np.clip(right - 1, 0, len(used) - 1)
        sh = sh[np.where(np.abs(used[left] - t_all) <= np.abs(used[right] - t_all), left, right)]
    weight = default_mouth_weight(rest_vertices) if mouth_weight is None else np.asarray(mouth_weight, np.float32)
    if weight.shape != (len(ts.uv),):
        raise ValueError(f"mouth_weight must have shape ({len(ts.uv)},), got {weight.shape}")
    return Appearance(texture_space=ts, albedo=res.albedo, sh=sh, mouth_weight=weight, rms=res.rms)
