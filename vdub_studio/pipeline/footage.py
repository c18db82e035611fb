"""Real-footage policies: where the synthesis fades back to the original picture (docs/user_guide.md, "Real footage").

A shot of real footage has stretches where the mouth must not be re-synthesised:
a head turned beyond what the face model renders well, a hand or a microphone
in front of the mouth, a face cut by the frame edge. Each policy here marks the
frames it concerns; :func:`synthesis_weight` turns the marks into one weight
per frame in [0, 1] that fades smoothly (a raised-cosine ramp over
``fade_frames``) to 0 on the marked frames and back. The renderer multiplies its
mix by that weight (:meth:`~vdub_studio.pipeline.appearance.ShotRenderer.strength_at`):
at 0 the frame is the original, bit for bit.

A face cut by the frame edge (:func:`at_frame_edge`) is left original the same way.

Head turn
---------
:func:`~vdub_studio.core.performance.head_angles` reads yaw and pitch from the capture's per-frame pose.
Frames beyond ``max_yaw_deg`` or ``max_pitch_deg`` (:class:`~vdub_studio.core.project.MethodParams`)
fade out. The defaults :data:`MAX_YAW_DEG` and :data:`MAX_PITCH_DEG` are
measured on the face model's own mesh by :func:`measure_pose_limits`: the
largest turn at which every outer-lip landmark is still in view (not hidden
by the face itself) and the 10 % most foreshortened triangles of the mouth
region keep at least :data:`MIN_FORESHORTENING` of their frontal image area
(beyond it the texture is stretched from a few pixels and the far lip corner
disappears; the table is in docs/user_guide.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vdub_studio.core.performance import head_angles

#: The 10 % most foreshortened mouth triangles must keep this fraction of their frontal image area.
MIN_FORESHORTENING = 0.25
#: Largest head yaw (degrees either way) rendered; measured by :func:`measure_pose_limits`.
MAX_YAW_DEG = 42.0
#: Largest head pitch (degrees either way) rendered; measured by :func:`measure_pose_limits`.
MAX_PITCH_DEG = 25.0
#: Frames over which the synthesis fades out before, and back in after, a frame it must not touch.
FADE_FRAMES = 4


def _turned(yaw_deg: float, pitch_deg: float) -> np.ndarray:
    """The pixel rotation of a face turned by ``yaw_deg`` about its vertical and ``pitch_deg`` about its horizontal axis."""
    a, b = np.radians(yaw_deg), np.radians(pitch_deg)
    ry = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    rx = np.array([[1, 0, 0], [0, np.cos(b), -np.sin(b)], [0, np.sin(b), np.cos(b)]])
    return np.diag([1.0, -1.0, -1.0]) @ rx @ ry


def pose_visibility(yaw_deg: float, pitch_deg: float, *, mesh=None, px_per_cm: float = 30.0) -> tuple[float, float]:
    """How well the mouth of the face model is seen at a head pose.

    Returns
    -------
    outer_lips_visible : float
        Fraction of the outer-lip landmarks not hidden by the face itself (z-buffer).
    foreshortening : float
        The 10th percentile, over the mouth region's triangles, of their image
        area relative to the frontal view.
    """
    from vdub_studio.capture import canonical_mesh
    from vdub_studio.core.face_geometry import OUTER_LOWER, OUTER_UPPER
    from vdub_studio.render.mouth import default_mouth_weight, mouth_opening
    from vdub_studio.render.raster import rasterise

    mesh = mesh or canonical_mesh()
    v = np.asarray(mesh.vertices, np.float64)
    tris = np.asarray(mesh.triangles)[~mouth_opening(mesh.triangles)]
    mouth = tris[default_mouth_weight(mesh.vertices)[tris].mean(axis=1) > 0.5]
    size = int(40 * px_per_cm)

    def project(rot: np.ndarray) -> np.ndarray:
        p = px_per_cm * v @ rot.T
        p[:, :2] += size / 2
        return p

    def areas(p: np.ndarray) -> np.ndarray:
        a, b, c = p[mouth[:, 0], :2], p[mouth[:, 1], :2], p[mouth[:, 2], :2]
        return 0.5 * np.abs((b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0])

    front = areas(project(_turned(0.0, 0.0)))
    p = project(_turned(yaw_deg, pitch_deg))
    r = rasterise(p, tris, width=size, height=size)
    ids = sorted(set(OUTER_UPPER + OUTER_LOWER))
    x, y = np.round(p[ids, 0]).astype(int), np.round(p[ids, 1]).astype(int)
    seen = r.depth[y, x] >= p[ids, 2] - 0.08 * px_per_cm   # within 0.8 mm of the nearest surface there
    return float(seen.mean()), float(np.percentile(areas(p) / np.maximum(front, 1e-9), 10))


def measure_pose_limits(*, step_deg: float = 1.0, mesh=None) -> tuple[float, float]:
    """The defaults :data:`MAX_YAW_DEG` and :data:`MAX_PITCH_DEG`, measured on the face model's mesh.

    For each axis, the largest turn (in steps of ``step_deg``, either way; the
    smaller of the two directions) at which :func:`pose_visibility` still sees
    every outer-lip landmark and a foreshortening of at least :data:`MIN_FORESHORTENING`.
    """
    def limit(axis: int, sign: float) -> float:
        good = 0.0
        a = step_deg
        while a <= 90.0:
            angles = (sign * a, 0.0) if axis == 0 else (0.0, sign * a)
            seen, fs = pose_visibility(*angles, mesh=mesh)
            if seen < 1.0 or fs < MIN_FORESHORTENING:
                break
            good, a = a, a + step_deg
        return good

    return min(limit(0, 1.0), limit(0, -1.0)), min(limit(1, 1.0), limit(1, -1.0))


def synthesis_weight(unusable: np.ndarray, fade_frames: int = FADE_FRAMES) -> np.ndarray:
    """One weight per frame: 0 on the ``unusable`` frames, ramping back to 1 over ``fade_frames`` around them.

    The ramp is a raised cosine of the distance to the nearest unusable frame,
    so the synthesis fades out and back in without a step.

    Examples
    --------
    >>> bad = np.zeros(9, bool); bad[4] = True
    >>> synthesis_weight(bad, 2).round(2).tolist()
    [1.0, 1.0, 0.75, 0.25, 0.0, 0.25, 0.75, 1.0, 1.0]
    """
    bad = np.asarray(unusable, bool)
    n = len(bad)
    if not bad.any():
        return np.ones(n)
    idx = np.flatnonzero(bad)
    t = np.arange(n)
    pos = np.searchsorted(idx, t)
    left = np.abs(t - idx[np.clip(pos - 1, 0, len(idx) - 1)])
    right = np.abs(idx[np.clip(pos, 0, len(idx) - 1)] - t)
    d = np.minimum(left, right).astype(np.float64)
    f = max(int(fade_frames), 0)
    if f == 0:
        return (d > 0).astype(np.float64)
    return np.where(d > f, 1.0, 0.5 - 0.5 * np.cos(np.pi * np.minimum(d, f + 1) / (f + 1)))


@dataclass(frozen=True)
class FootagePolicy:
    """Which frames each real-footage policy keeps original, and the resulting synthesis weight.

    Attributes
    ----------
    yaw, pitch : ndarray, shape (f,)
        Head angles in degrees (NaN where the face is not tracked).
    turned : ndarray, shape (f,), bool
        Frames beyond the pose limits.
    at_edge : ndarray, shape (f,), bool, or None
        Frames where part of the rendered region (the mouth, chin and cheeks)
        is within :data:`EDGE_MARGIN_PX` of the frame edge or beyond it: left original.
    covered, occluded : ndarray, shape (f,), bool, or None
        Frames whose mouth is mostly covered (kept original whole), and frames
        where something covers part of it (its pixels kept); None without the test.
    weight : ndarray, shape (f,)
        The synthesis weight (:func:`synthesis_weight` of every policy's frames).
    max_yaw_deg, max_pitch_deg : float
        The limits used.
    fade_frames : int
    """

    yaw: np.ndarray
    pitch: np.ndarray
    turned: np.ndarray
    weight: np.ndarray
    max_yaw_deg: float
    max_pitch_deg: float
    fade_frames: int
    at_edge: np.ndarray | None = None   #: frames whose rendered region reaches the frame edge
    covered: np.ndarray | None = None   #: frames whose mouth region is covered over :data:`COVERED_SHARE`
    occluded: np.ndarray | None = None  #: frames where an occluder's pixels are kept original
    disturbed: np.ndarray | None = None  #: frames whose tracking was disturbed (the model's residual)

    @property
    def faded(self) -> np.ndarray:
        """Frames whose synthesis is weakened (weight below 1)."""
        return self.weight < 1.0

    def summary(self) -> dict:
        """The figures ``info``, the pre-flight and the metrics panel show."""
        known = np.isfinite(self.yaw)
        return {
            "yaw_range_deg": [round(float(np.nanmin(self.yaw)), 1), round(float(np.nanmax(self.yaw)), 1)]
            if known.any() else None,
            "pitch_range_deg": [round(float(np.nanmin(self.pitch)), 1), round(float(np.nanmax(self.pitch)), 1)]
            if known.any() else None,
            "max_yaw_deg": self.max_yaw_deg, "max_pitch_deg": self.max_pitch_deg, "fade_frames": self.fade_frames,
            "turned_frames": int(self.turned.sum()),
            "edge_frames": None if self.at_edge is None else int(self.at_edge.sum()),
            "occluded_frames": None if self.occluded is None else int(self.occluded.sum()),
            "covered_frames": None if self.covered is None else int(self.covered.sum()),
            "disturbed_frames": None if self.disturbed is None else int(self.disturbed.sum()),
            "kept_original_frames": int(np.count_nonzero(self.weight <= 0.0)),
            "faded_frames": int(np.count_nonzero(self.faded)),
        }


#: A frame whose lips the face model explains this many robust deviations worse than the shot's usual
#: (docs/user_guide.md, "Real footage": the clean shared clips reach at most 5.3) had its tracking disturbed.
RESIDUAL_Z = 8.0


def disturbed_frames(track, model) -> np.ndarray:
    """Frames whose tracked lips the actor's face model cannot explain: something disturbed the tracking.

    Per frame, the RMS over the lip vertices of the model's residual
    (:func:`~vdub_studio.render.detail.model_residual`, the tracked mesh minus
    the model's mesh for the frame's own weights); a frame is disturbed when it
    lies more than :data:`RESIDUAL_Z` robust deviations (1.4826 MAD) above the
    shot's median and over twice it. A hand that pulls the landmarks off the
    lips shows here even where its colour matches the skin.

    Returns
    -------
    ndarray, shape (f,), bool
        False on frames that are not tracked (or interpolated).
    """
    from vdub_studio.core.face_geometry import LIP_INDICES
    from vdub_studio.render.detail import model_residual

    ok = np.asarray(track.valid, bool) & ~np.asarray(track.interpolated, bool)
    out = np.zeros(len(ok), bool)
    if ok.sum() < 10:
        return out
    idx = np.flatnonzero(ok)
    res = model_residual(np.asarray(track.canonical)[idx], np.asarray(track.weights(model.names))[idx], model)
    rms = np.sqrt((np.asarray(res, np.float64)[:, list(LIP_INDICES)] ** 2).sum(-1).mean(-1))
    med = float(np.median(rms))
    mad = 1.4826 * float(np.median(np.abs(rms - med)))
    if not mad > 0:
        return out
    out[idx] = (rms > med + RESIDUAL_Z * mad) & (rms > 2.0 * med)
    return out


#: A rendered region closer than this (pixels) to the frame edge counts as cut by it.
EDGE_MARGIN_PX = 2.0


def rendered_vertices() -> np.ndarray:
    """Ids of the mesh vertices the mouth render may move (weight at least 0.5: mouth, chin, cheeks)."""
    from vdub_studio.capture import canonical_mesh
    from vdub_studio.render.mouth import default_mouth_weight

    return np.flatnonzero(default_mouth_weight(canonical_mesh().vertices) >= 0.5)


def at_frame_edge(landmarks: np.ndarray, width: int, height: int, *, margin: float = EDGE_MARGIN_PX) -> np.ndarray:
    """Frames whose rendered region (:func:`rendered_vertices`) reaches within ``margin`` of the frame edge.

    A face cut by the frame edge is left original (faded): the mouth render and
    the jaw warp need the whole lower face, and a blend cut by the edge would show.
    Frames without a face (NaN landmarks) are not at the edge.
    """
    pts = np.asarray(landmarks)[:, rendered_vertices(), :2]
    with np.errstate(invalid="ignore"):
        x, y = pts[..., 0], pts[..., 1]
        out = (x < margin) | (x > width - 1 - margin) | (y < margin) | (y > height - 1 - margin)
    return out.any(axis=1)


def footage_policy(track, params, occlusion: "Occlusion | None" = None,
                   disturbed: np.ndarray | None = None) -> FootagePolicy:
    """The real-footage policies of a shot for the current parameters.

    Parameters
    ----------
    track : FaceTrack
        The target's capture.
    params : MethodParams
        ``max_yaw_deg``, ``max_pitch_deg``, ``fade_frames`` and ``keep_occluders``.
    occlusion : Occlusion, optional
        The shot's occlusion test (:func:`occlusion_stage`); without it no frame is occluded.
    disturbed : ndarray, shape (f,), bool, optional
        Frames whose tracking something disturbed (:func:`disturbed_frames`): kept original with the occluders.

    Returns
    -------
    FootagePolicy
    """
    yaw, pitch = np.degrees(head_angles(np.asarray(track.rotation))[:, :2]).T
    with np.errstate(invalid="ignore"):
        turned = (np.abs(yaw) > float(params.max_yaw_deg)) | (np.abs(pitch) > float(params.max_pitch_deg))
    fade = int(params.fade_frames)
    unusable = turned.copy()
    at_edge = None
    lm = getattr(track, "landmarks", None)
    if lm is not None:
        at_edge = at_frame_edge(np.asarray(lm), int(track.width), int(track.height))
        unusable |= at_edge
    covered = occluded = None
    if occlusion is not None and getattr(params, "keep_occluders", True):
        occluded = np.asarray(occlusion.share) > 0
        covered = np.asarray(occlusion.share) > COVERED_SHARE
        unusable |= covered
    if disturbed is not None and getattr(params, "keep_occluders", True):
        unusable |= np.asarray(disturbed, bool)
    return FootagePolicy(yaw=yaw, pitch=pitch, turned=turned, weight=synthesis_weight(unusable, fade),
                         max_yaw_deg=float(params.max_yaw_deg), max_pitch_deg=float(params.max_pitch_deg),
                         fade_frames=fade, at_edge=at_edge, covered=covered, occluded=occluded,
                         disturbed=None if disturbed is None else np.asarray(disturbed, bool))


class ShotFootage:
    """The real-footage policies of one shot, as the renderer asks for them.

    The policy is recomputed only when one of its parameters changes (the
    editor's inspector), so asking per frame costs a lookup.

    Parameters
    ----------
    track : FaceTrack
        The target's capture.
    """

    def __init__(self, track, occlusion: "Occlusion | None" = None, appearance=None,
                 disturbed: np.ndarray | None = None) -> None:
        import threading

        self.track = track
        self.occlusion = occlusion
        self.disturbed = disturbed
        self._region = None if appearance is None else _mouth_region(appearance)
        self._lock = threading.Lock()
        self._key: tuple | None = None
        self._policy: FootagePolicy | None = None

    def policy(self, params) -> FootagePolicy:
        """:func:`footage_policy` for ``params`` (cached while they stay the same)."""
        key = (float(params.max_yaw_deg), float(params.max_pitch_deg), int(params.fade_frames),
               bool(params.keep_occluders))
        with self._lock:
            if key != self._key:
                self._policy, self._key = footage_policy(self.track, params, self.occlusion, self.disturbed), key
            return self._policy

    def weight_at(self, t: int, params) -> float:
        """The synthesis weight of frame ``t`` (1 outside the shot)."""
        w = self.policy(params).weight
        return float(w[t]) if 0 <= t < len(w) else 1.0

    def occluder(self, t: int, rgb, params, *, frame_size: tuple[int, int] | None = None):
        """What covers the mouth in frame ``t`` (:class:`~vdub_studio.render.occlusion.Occluder`), or None.

        Found again in the frame being rendered (only on the frames the
        occlusion stage marked), so nothing per pixel is kept for the shot.
        ``rgb`` is the frame, or a ``read(box)`` callable with ``frame_size`` (h, w)
        (:meth:`~vdub_studio.pipeline.appearance.ShotRenderer.render_patch`).
        """
        from vdub_studio.render.occlusion import find_occluder

        occ = self.occlusion
        if (occ is None or occ.look is None or self._region is None or not getattr(params, "keep_occluders", True)
                or not (0 <= t < len(occ.share)) or occ.share[t] <= 0 or not self.track.valid[t]):
            return None
        ts, tris, _ = self._region
        return find_occluder(rgb, self.track.landmarks[t, :len(ts.uv)], ts.texel_coords, tris, occ.look,
                             frame_size=frame_size)


def footage_info(project, track) -> dict:
    """The real-footage section of ``vdub-studio info``: the policies' parameters and the frames they keep.

    The occlusion figures come from the occlusion stage's cache (None before a render has run it).
    """
    return footage_policy(track, project.params, cached_occlusion(project, track)).summary()


def cached_occlusion(project, track) -> "Occlusion | None":
    """The occlusion stage's per-frame shares if the cache holds them for this track (never computes)."""
    from vdub_studio.pipeline import stages
    from vdub_studio.pipeline.cache import StageCache

    hit = StageCache(project.cache_dir).get(_share_key(stages.capture_key(project, "target")))
    if hit is None or len(hit.get("share", ())) != track.n_frames:
        return None
    return Occlusion(look=None, share=np.asarray(hit["share"], np.float64))


# ---------------------------------------------------------------- occlusion
#: Bump when the occlusion stage gives another result for the same input.
OCCLUSION_VERSION = 2
#: Frames sampled (evenly over the shot's tracked frames) to learn the actor's mouth look.
LEARN_FRAMES = 40
#: A frame whose mouth region is covered over this share keeps the original whole (faded like a head turn).
COVERED_SHARE = 0.5


@dataclass(frozen=True)
class Occlusion:
    """The occlusion test of one shot: the actor's mouth look, and per frame the share covered.

    Attributes
    ----------
    look : MouthLook
        :func:`~vdub_studio.render.occlusion.learn_mouth_look` of the shot.
    share : ndarray, shape (f,)
        Share of the judged mouth region covered by something else (0 where
        nothing is, and on frames without a face).
    """

    look: object
    share: np.ndarray

    @property
    def frames(self) -> np.ndarray:
        """Frames where something covers part of the mouth region."""
        return self.share > 0


def _mouth_region(appearance):
    from vdub_studio.render.mouth import mouth_triangles, texel_box

    ts = appearance.texture_space
    tris = mouth_triangles(ts.triangles, appearance.mouth_weight)
    return ts, tris, texel_box(ts.texel_coords, tris, ts.size)


def _learn_sample(rgb: np.ndarray, track, t: int, ts, box):
    """The unwrap of frame ``t``'s mouth region into the texel ``box`` (what the look is learned from)."""
    from vdub_studio.render.raster import rasterise
    from vdub_studio.render.texture import face_crop, unwrap

    face, v_box = face_crop(rgb, track.landmarks[t, :len(ts.uv)])
    raster = rasterise(v_box, ts.triangles, width=face.shape[1], height=face.shape[0])
    return unwrap(face, v_box, ts, raster=raster, box=box)


def _learn_samples(frames, track, ts, box, wanted: set):
    from vdub_studio.media.analysis import as_rgb

    for t, frame in frames:
        if t not in wanted:
            continue   # converted to RGB only when used
        yield _learn_sample(as_rgb(frame), track, t, ts, box)


def learn_frames(track) -> np.ndarray:
    """The frames the mouth's look is learned from: :data:`LEARN_FRAMES` spread evenly over the tracked ones."""
    usable = np.flatnonzero(np.asarray(track.valid) & ~np.asarray(track.interpolated))
    if usable.size == 0:
        return usable
    return usable[np.unique(np.linspace(0, usable.size - 1, min(LEARN_FRAMES, usable.size)).round().astype(int))]


@dataclass(frozen=True)
class LearnedLook:
    """The actor's mouth look learned in another stage's pass, and the occlusion cache key it was learned for."""

    key: str
    look: object


class LookLearner:
    """Learns the actor's mouth look from the frames another pass over the shot converts (the appearance's:
    :func:`~vdub_studio.pipeline.appearance.appearance_stage` ``also``), so that :func:`occlusion_stage`
    decodes the shot once, not twice.

    Parameters
    ----------
    track : FaceTrack
    texture_space : TextureSpace
        The appearance's (the canonical mesh's UVs at the appearance's size).
    mouth_weight : ndarray
        The appearance's blend weight (it picks the mouth region's triangles).
    track_key : str
        The target capture's key.
    """

    def __init__(self, track, texture_space, mouth_weight, *, track_key: str) -> None:
        from vdub_studio.render.mouth import mouth_triangles, texel_box

        self._track, self._ts = track, texture_space
        tris = mouth_triangles(texture_space.triangles, mouth_weight)
        self._box = texel_box(texture_space.texel_coords, tris, texture_space.size)
        self.key = occlusion_key(track_key, tris, texture_space.size)
        self._picks = set(int(t) for t in learn_frames(track)) if self._box is not None else set()
        self._samples: dict[int, tuple] = {}

    def wants(self, t: int) -> bool:
        """Whether frame ``t`` is one the look is learned from."""
        return t in self._picks

    def visit(self, t: int, rgb: np.ndarray) -> None:
        """Take frame ``t`` (RGB; only the face's box is read) if it is one of the picks."""
        if t in self._picks and t not in self._samples:
            self._samples[t] = _learn_sample(rgb, self._track, t, self._ts, self._box)

    def learned(self) -> LearnedLook | None:
        """The look, once every pick was seen (None otherwise: the occlusion stage then learns it itself)."""
        from vdub_studio.render.occlusion import learn_mouth_look

        if not self._picks or set(self._samples) != self._picks:
            return None
        return LearnedLook(self.key, learn_mouth_look([self._samples[t] for t in sorted(self._samples)], self._box))


def detect_occlusion(frames_factory, track, appearance, *, progress=None, look=None) -> Occlusion:
    """Learn the actor's mouth look from the shot and measure, per frame, how much of it is covered.

    Parameters
    ----------
    frames_factory : callable
        Returns a fresh iterator of ``(index, frame)`` over the shot (called twice: learn, then test); a
        frame is RGB ``uint8`` or a decoded ``av.VideoFrame``, of which only what is looked at is
        converted (the learned frames, and each frame's mouth box).
    track : FaceTrack
    appearance : Appearance
        For the texture space and the mouth region's triangles.
    progress : Progress, optional
    look : MouthLook, optional
        The look learned already (:class:`LookLearner`): the learning pass is skipped.

    Returns
    -------
    Occlusion
    """
    from vdub_studio.core.progress import null_progress
    from vdub_studio.media.analysis import box_reader, frame_size
    from vdub_studio.render.occlusion import find_occluder, learn_mouth_look

    progress = progress or null_progress()
    ts, tris, box = _mouth_region(appearance)
    pick = learn_frames(track)
    share = np.zeros(track.n_frames)
    if pick.size == 0 or box is None:
        return Occlusion(look=None, share=share)
    if look is None:
        progress.update(0.0, message="learning the actor's mouth")
        look = learn_mouth_look(_learn_samples(frames_factory(), track, ts, box, set(int(t) for t in pick)), box)
    n = track.n_frames
    for t, frame in frames_factory():
        if 0 <= t < n and track.valid[t]:
            w, h = frame_size(frame)
            share[t] = find_occluder(box_reader(frame), track.landmarks[t, :len(ts.uv)], ts.texel_coords, tris,
                                     look, frame_size=(h, w)).share
        progress.update(min(t + 1, n), n, "looking for hands in front of the mouth")
    return Occlusion(look=look, share=persistent(share))


#: Something in front of the mouth stays at least this many frames (0.12 s at 25 fps): shorter runs of
#: frames that look different are the actor's own (lips rolled in, teeth where the tracker put a lip).
MIN_OCCLUDED_FRAMES = 3


def persistent(share: np.ndarray, min_frames: int = MIN_OCCLUDED_FRAMES) -> np.ndarray:
    """``share`` with runs of fewer than ``min_frames`` covered frames set to 0.

    Examples
    --------
    >>> persistent(np.array([0, 0.2, 0, 0.1, 0.3, 0.2, 0]), 3).tolist()
    [0.0, 0.0, 0.0, 0.1, 0.3, 0.2, 0.0]
    """
    from vdub_studio.capture.temporal import runs

    out = np.asarray(share, np.float64).copy()
    for a, b in runs(out > 0):
        if b - a < min_frames:
            out[a:b] = 0.0
    return out


def occlusion_key(track_key: str, tris, size: int) -> str:
    """Cache key of the occlusion test: the target's capture, the mouth region's triangles, the texture's size."""
    from vdub_studio.pipeline.cache import stage_key

    return stage_key("detect_occlusion", OCCLUSION_VERSION, inputs=[track_key, np.asarray(tris)],
                     params={"size": int(size)})


def occlusion_stage(project, track, appearance, *, track_key: str, progress=None,
                    learned: LearnedLook | None = None) -> Occlusion:
    """:func:`detect_occlusion` of the project's target, cached by content (the track and the mouth region).

    ``learned``: the look learned in the appearance's pass (:class:`LookLearner`), used when it was learned
    for this very key; the shot is then decoded once here, to test every frame.
    """
    from vdub_studio.media import iter_frames, probe
    from vdub_studio.media.decode import iter_video_frames
    from vdub_studio.pipeline.cache import StageCache, stage_key
    from vdub_studio.render.occlusion import MouthLook

    ts, tris, box = _mouth_region(appearance)
    cache = StageCache(project.cache_dir)
    key = occlusion_key(track_key, tris, ts.size)
    hit = cache.get(key)
    if hit is not None and "share" in hit and len(hit["share"]) == track.n_frames:
        look = None
        if "median" in hit:
            look = MouthLook(box=tuple(int(b) for b in hit["box"]), median=hit["median"], spread=hit["spread"],
                             known=hit["known"].astype(bool), frames=int(hit["frames"]))
        return Occlusion(look=look, share=np.asarray(hit["share"], np.float64))
    path = project.target_path()
    rotated = bool(probe(path).rotation % 360)   # the track is in the rotated (display) picture

    def frames():
        # decoded frames as they are: only the learned frames and each frame's mouth box become RGB
        return iter_frames(path) if rotated else iter_video_frames(path)
    occ = detect_occlusion(frames, track, appearance, progress=progress,
                           look=learned.look if learned is not None and learned.key == key else None)
    arrays = {"share": occ.share}
    if occ.look is not None:
        lk = occ.look
        arrays.update(box=np.asarray(lk.box), median=lk.median, spread=lk.spread, known=lk.known,
                      frames=np.asarray(lk.frames))
    cache.put(key, arrays)
    cache.put(_share_key(track_key), {"share": occ.share})   # what ``info`` reads without the face model
    return occ


def _share_key(track_key: str) -> str:
    from vdub_studio.pipeline.cache import stage_key

    return stage_key("occlusion_share", OCCLUSION_VERSION, inputs=[track_key])
