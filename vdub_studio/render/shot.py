"""Whole-shot rendering: estimate the actor's appearance once, then stream the frames.

:func:`estimate_appearance` runs the albedo/lighting estimation over the target
frames (streamed; by default every second frame is enough), and
:func:`render_shot` yields the composited frames one at a time, so memory does
not grow with the length of the shot. Frames without a usable face, or with
nothing to change, pass through bit-identical.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass

import numpy as np

from vdub_studio.core.performance import FaceTrack
from vdub_studio.core.progress import Progress, null_progress
from vdub_studio.render.lighting import estimate_albedo_lighting
from vdub_studio.render.mouth import (
    camera_normals,
    default_mouth_weight,
    project,
    render_mouth,
    track_observations,
)
from vdub_studio.render.texture import TextureSpace

__all__ = ["Appearance", "estimate_appearance", "render_shot"]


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


def render_shot(
    frames: Iterable[tuple[int, np.ndarray]],
    track: FaceTrack,
    synth_canonical: np.ndarray | Callable[[int], np.ndarray | None],
    appearance: Appearance,
    *,
    strength: float | np.ndarray = 1.0,
    detail: Callable[[int], np.ndarray | None] | None = None,
    feather_px: float | None = None,
    jaw_falloff_px: float | None = None,
    color_match: str | None = None,
    progress: Progress | None = None,
) -> Iterator[tuple[int, np.ndarray]]:
    """Stream the composited frames of a shot.

    Parameters
    ----------
    frames : iterable of (index, rgb uint8)
        The decoded target frames.
    track : FaceTrack
        The target's capture (pose per frame, original landmarks).
    synth_canonical : ndarray, shape (f, 468, 3), or callable
        The synthesised mesh per frame in the canonical frame (cm), or a
        function of the frame index returning it (None: keep the frame).
    appearance : Appearance
    strength : float or ndarray, shape (f,)
        Interpolation between the original (0) and the synthesised mouth (1),
        per frame or global.
    detail : callable, optional
        Frame index -> detail-ratio texture (or None).
    feather_px, jaw_falloff_px, color_match
        Passed to :func:`~vdub_studio.render.mouth.render_mouth`.
    progress : Progress, optional
        Updated per frame; cancelling raises ``Cancelled``.

    Yields
    ------
    index : int
    frame : ndarray, shape (h, w, 3), uint8
        Bit-identical to the input outside the frame's change region, and
        entirely so where the face is invalid or ``strength`` is 0.
    """
    progress = progress or null_progress()
    f = track.n_frames
    s_const, s_all = 1.0, None
    if np.ndim(strength) == 0:
        s_const = float(strength)
    else:
        s_all = np.asarray(strength, dtype=np.float64)
        if s_all.shape != (f,):
            raise ValueError(f"strength must be a float or have shape ({f},), got {s_all.shape}")
    if callable(synth_canonical):
        get = synth_canonical
    else:
        arr = np.asarray(synth_canonical)
        if arr.shape != (f, len(appearance.texture_space.uv), 3):
            raise ValueError(f"synth_canonical must have shape ({f}, 468, 3), got {arr.shape}")

        def get(t: int) -> np.ndarray:
            return arr[t]
    tris = appearance.texture_space.triangles
    done = 0
    for t, rgb in frames:
        s = s_const if s_all is None else (float(s_all[t]) if t < f else 0.0)
        x = get(t) if (t < f and track.valid[t] and s > 0) else None
        if x is None or not np.all(np.isfinite(x)):
            yield t, rgb
        else:
            out = render_mouth(
                rgb,
                original_vertices_px=track.landmarks[t, : len(x)],
                synth_vertices_px=project(x, track.rotation[t], track.scale[t], track.translation[t]),
                synth_normals=camera_normals(x, tris, track.rotation[t]),
                texture_space=appearance.texture_space,
                albedo=appearance.albedo,
                sh=appearance.lighting(t),
                mouth_weight=appearance.mouth_weight,
                detail=None if detail is None else detail(t),
                feather_px=feather_px,
                jaw_falloff_px=jaw_falloff_px,
                strength=s,
                color_match=color_match,
            )
            yield t, out.frame
        done += 1
        progress.update(done, f, f"rendering frame {t + 1}")
