"""The appearance half of the method over a project: appearance model and per-frame rendering.

:func:`appearance_stage` estimates the actor's albedo and lighting once per
shot (cached by content). A :class:`ShotRenderer` then draws any target frame
with the synthesised mouth: the synthesised mesh of that frame, posed like the
original, textured with ``albedo x shading x detail`` where the detail ratio
comes from the retrieved target frames ``i(t)`` smoothed over a short Gaussian
window (docs/method.md sections 5 and 6). Export and preview both render
through it, so the preview is exactly what the export writes.
"""

from __future__ import annotations

import copy
import threading
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from cachetools import LRUCache

from vdub_studio.core.errors import Cancelled
from vdub_studio.core.performance import FaceTrack
from vdub_studio.core.progress import Progress, null_progress
from vdub_studio.core.project import Project, ProjectSnapshot
from vdub_studio.pipeline.cache import StageCache, stage_key

APPEARANCE_VERSION = 1
#: Bytes the renderer keeps in memory (one cache for every kind: detail ratios of retrieved
#: frames, about 0.2 MB each at 256 x 256; their smoothed windows, 0.8 MB; interior crops,
#: 60 KB to 0.2 MB; geometric residuals, 5.6 KB). What :meth:`ShotRenderer.prepare` reads
#: goes to disk (the project's cache, :class:`~vdub_studio.pipeline.frame_store.KeptFrames`, or
#: a :class:`~vdub_studio.pipeline.frame_store.FrameStore`), not here.
CACHE_BYTES = 48 * 2 ** 20
_MISSING = object()


def _nbytes(value) -> int:
    """Size of a cached value (an array, None, or a tuple of them and floats) for the byte bound."""
    parts = value if isinstance(value, tuple) else (value,)
    return 64 + sum(int(p.nbytes) for p in parts if isinstance(p, np.ndarray))


def lower_face_weight(model, rest_vertices: np.ndarray) -> np.ndarray:
    """Per-vertex blend weight: the face model's mouth mask within the lower face.

    The mouth mask (docs/method.md section 2) is large wherever the mouth shapes move a
    vertex, which on a video-fitted model includes some motion far from the
    mouth; multiplying it by a smooth lower-face prior keeps the changed region
    on the mouth, chin and cheeks.
    """
    from vdub_studio.render.mouth import default_mouth_weight
    from vdub_studio.synthesis.face_model import mouth_mask

    return (np.clip(mouth_mask(model), 0.0, 1.0) * default_mouth_weight(rest_vertices)).astype(np.float32)


#: Every this many frames is unwrapped for the appearance estimate (the estimate's own default).
APPEARANCE_STEP = 2


def appearance_stage(project: Project, track: FaceTrack, model, *, track_key: str,
                     progress: Progress | None = None, also=None):
    """The actor's appearance for the shot (albedo, lighting, blend weight), cached.

    It is given the document as a snapshot and draws from it alone, never
    from the live project the editor keeps editing: :meth:`with_document`
    gives a job (a preview, an export, the metrics) this renderer with the
    snapshot taken when the job was asked for, sharing the caches, the motion
    and the reader, so an edit made while the job runs cannot change its frames.

    Parameters
    ----------
    doc : ProjectSnapshot
        The document it draws (held as ``project``: its ``params``, ``events``, ``teeth_frame``).
    track : FaceTrack
        The target's capture.
    model : FaceModel
        The target's face model (for the mouth mask).
    track_key : str
        Content key of ``track`` (the capture stage key).
    progress : Progress, optional
    also : optional
        A second consumer of the estimate's pass over the shot, with ``wants(index) -> bool`` and
        ``visit(index, picture)`` (:func:`~vdub_studio.pipeline.face_frames.face_frames`; the
        occlusion test's learner, :class:`~vdub_studio.pipeline.footage.LookLearner`); not called
        when the appearance comes from the cache.

    Returns
    -------
    Appearance
    """
    from vdub_studio.capture import canonical_mesh
    from vdub_studio.pipeline.face_frames import face_frames
    from vdub_studio.render.shot import Appearance, estimate_appearance
    from vdub_studio.render.texture import TextureSpace

    progress = progress or null_progress()
    mesh = canonical_mesh()
    weight = lower_face_weight(model, mesh.vertices)
    cache = StageCache(project.cache_dir)
    key = stage_key("estimate_appearance", APPEARANCE_VERSION, inputs=[track_key, weight])
    hit = cache.get(key)
    if hit is not None and not _usable_appearance(hit, weight):
        cache.drop(key)  # damaged (values, shapes, missing arrays): estimated again below
        hit = None
    if hit is not None:
        ts = TextureSpace.build(mesh.uv, mesh.triangles, size=int(hit["albedo"].shape[0]))
        progress.update(1.0, message="appearance: cached")
        return Appearance(texture_space=ts, albedo=hit["albedo"], sh=hit["sh"], mouth_weight=hit["mouth_weight"],
                          rms=float(hit["rms"]))
    usable = np.asarray(track.valid) & ~np.asarray(track.interpolated)

    def wanted(pos: int, t: int) -> bool:   # the frames the estimate unwraps (every APPEARANCE_STEP-th), and also's
        return bool((pos % APPEARANCE_STEP == 0 and usable[t]) or (also is not None and also.wants(t)))

    # one decode; only the face's box of the frames looked at is converted (pipeline/face_frames.py)
    frames = lambda: face_frames(project.target_path(), track, wanted,  # noqa: E731
                                 visit=None if also is None else also.visit)
    app = estimate_appearance(frames, track, uv=mesh.uv, triangles=mesh.triangles, rest_vertices=mesh.vertices,
                              mouth_weight=weight, frame_step=APPEARANCE_STEP, progress=progress)
    cache.put(key, {"albedo": app.albedo, "sh": app.sh, "mouth_weight": app.mouth_weight,
                    "rms": np.array(app.rms)})
    return app


#: Bumped when what a prepare pass keeps of a retrieved frame (its detail, its interior crop) changes.
KEPT_FRAMES_VERSION = 1


def kept_frames(project: Project, appearance, *, track_key: str):
    """Where a renderer of the project keeps what it reads of retrieved frames: the project's cache.

    The detail ratio of a frame derives from the frame, its capture and the
    appearance (albedo, lighting, the mouth's weight that sets the texel box);
    its interior crop from the frame and its capture: the keys are made from
    the content of these, so an edit of the appearance reads the frames again
    and nothing stale is ever drawn.

    Returns
    -------
    KeptFrames
    """
    from vdub_studio.pipeline.frame_store import KeptFrames

    app = appearance
    detail = stage_key("kept_detail", KEPT_FRAMES_VERSION,
                       inputs=[track_key, np.asarray(app.albedo), np.asarray(app.sh), np.asarray(app.mouth_weight)],
                       params={"size": int(app.texture_space.size)})
    interior = stage_key("kept_interior", KEPT_FRAMES_VERSION, inputs=[track_key])
    return KeptFrames(StageCache(project.cache_dir), {"detail": detail, "interior": interior})


def _usable_appearance(hit: dict, weight: np.ndarray) -> bool:
    """Whether cached appearance arrays have the names, shapes and finite values the renderer needs."""
    try:
        albedo, sh, mw, rms = hit["albedo"], hit["sh"], hit["mouth_weight"], hit["rms"]
    except KeyError:
        return False
    arrays = (albedo, sh, mw, rms)
    if any(not np.issubdtype(a.dtype, np.number) or not np.isfinite(a).all() for a in arrays):
        return False
    return (albedo.ndim == 3 and albedo.shape[0] == albedo.shape[1] and albedo.shape[2] == 3 and albedo.shape[0] > 0
            and sh.ndim == 2 and sh.shape[0] == 9 and mw.shape == np.shape(weight) and rms.size == 1)


@dataclass(frozen=True)
class RenderedFrame:
    """One rendered target frame.

    Attributes
    ----------
    frame : ndarray, shape (h, w, 3), uint8
    roi : (x0, y0, x1, y1), or None
        The box the render worked in; nothing outside it differs from the
        original (None: the frame is the original).
    roi_region : ndarray, shape (y1 - y0, x1 - x0), bool, or None
        Where, inside ``roi``, the frame may differ from the original.
    inner_lip_px : ndarray, shape (20, 2), or None
        The rendered mouth's inner-lip contour in pixels (where the drawn lips
        meet the interior; None where nothing was rendered).
    """

    frame: np.ndarray
    roi: tuple[int, int, int, int] | None = None
    roi_region: np.ndarray | None = None
    inner_lip_px: np.ndarray | None = None

    @property
    def change_region(self) -> np.ndarray | None:
        """Where the frame may differ from the original, shape (h, w), bool (None: it is the original).

        Made on request (an export does not need it; it grows with the frame).
        """
        if self.roi is None or self.roi_region is None:
            return None
        x0, y0, x1, y1 = self.roi
        out = np.zeros(self.frame.shape[:2], bool)
        out[y0:y1, x0:x1] = self.roi_region
        return out


class ShotRenderer:
    """Renders target frames with the synthesised mouth.

    It is given the document as a snapshot and draws from it alone, never
    from the live project the editor keeps editing: :meth:`with_document`
    gives a job (a preview, an export, the metrics) this renderer with the
    snapshot taken when the job was asked for, sharing the caches, the motion
    and the reader, so an edit made while the job runs cannot change its frames.

    Parameters
    ----------
    doc : ProjectSnapshot
        The document it draws (held as ``project``: its ``params``, ``events``, ``teeth_frame``).
    track : FaceTrack
        The target's capture.
    motion : MotionResult
        Synthesised weights, geometry and retrieved indices.
    appearance : Appearance
    geometry_detail : bool, default True
        Add the retrieved frames' geometric detail to the synthesised mesh
        (:meth:`geometry_detail`); off, the mesh is the model's alone.
    cache_bytes : int
        Bound of the in-memory cache (:data:`CACHE_BYTES`).
    footage : ShotFootage, optional
        The real-footage policies (:mod:`vdub_studio.pipeline.footage`): their
        weight multiplies the mix (:meth:`strength_at`), and what covers the
        mouth keeps its pixels (:meth:`render_patch`).
    target : path
        The target clip (``Project.target_path()``), read for the retrieved frames.
    kept : KeptFrames, optional
        Where what :meth:`prepare` reads is kept beyond this renderer (the
        project's cache: :func:`kept_frames`); without it, in a temporary file
        that goes with the renderer.
    """

    #: The renderer a :meth:`with_document` view was made from (None: this one owns the reader and the store).
    _view_of: "ShotRenderer | None" = None

    def __init__(self, doc: ProjectSnapshot, track: FaceTrack, motion, appearance, *, target: str | Path,
                 geometry_detail: bool = True, cache_bytes: int = CACHE_BYTES, footage=None, kept=None) -> None:
        from vdub_studio.media import VideoReader
        from vdub_studio.pipeline.frame_store import FrameStore

        self.footage = footage   #: the real-footage policies (pipeline/footage.py: ShotFootage), or None
        self.project: ProjectSnapshot = doc   #: the document drawn (a snapshot, never the live project)
        self.track = track
        self.motion = motion
        self.appearance = appearance
        self.geometry_detail_enabled = bool(geometry_detail)
        self._reader = VideoReader(Path(target))
        self._lock = threading.RLock()
        self._teeth: dict = {}   #: teeth proxies by the frame chosen (None: automatic), shared with the views
        self._box: tuple[int, int, int, int] | None = None
        # one keyed cache, bounded by bytes; keys name the kind, the model revision where
        # the value depends on the face model, and the frame
        self._cache: LRUCache = LRUCache(maxsize=int(cache_bytes), getsizeof=_nbytes)
        self._store = FrameStore()
        #: what prepare passes keep in the project's cache across renders (pipeline/frame_store.py: KeptFrames)
        self._kept = kept
        # what a prepare running beside the render will still store (the render waits for it, not a seek)
        self._pending: dict = {}
        self._revision = 0
        self._model = None
        self._own_weights: np.ndarray | None = None

    @property
    def strength(self) -> float:
        """Global mix of the synthesised mouth (the inspector's interpolation), in [0, 1]."""
        return float(np.clip(self.project.params.interpolation, 0.0, 1.0))

    def strength_at(self, t: int) -> float:
        """Mix of the synthesised mouth at frame ``t``: the global one times that of any mix event.

        A mix event weighs the synthesised mouth by its strength inside the
        interval and ramps back linearly over ``closure_window`` frames outside it
        (:func:`~vdub_studio.render.composite.mix_strength`).
        """
        from vdub_studio.core.events import EventKind
        from vdub_studio.render.composite import mix_strength

        mixes = [e for e in self.project.events if e.kind == EventKind.MIX]
        s = mix_strength(t, float(self.track.fps), self.strength, mixes, int(self.project.params.closure_window))
        if self.footage is not None and s > 0:   # head turn, occlusion, frame edge: fade to the original
            s *= self.footage.weight_at(t, self.project.params)
        return float(np.clip(s, 0.0, 1.0))

    @property
    def driven(self) -> np.ndarray:
        """Frames whose mouth comes from the dubber or an event; elsewhere the actor's own motion stays."""
        m = self.motion
        cov = np.asarray(getattr(m.transfer, "coverage", np.ones(self.track.n_frames, bool)), bool)
        return cov | np.asarray(m.enforcement.enforced, bool)

    def set_motion(self, motion) -> None:
        """Render with an updated motion result from now on (views made before keep theirs)."""
        self.motion = motion

    def with_document(self, doc: ProjectSnapshot) -> "ShotRenderer":
        """This renderer drawing ``doc``: the same motion, caches and reader, another document.

        What a job renders from, made when the job is asked for: a later
        :meth:`set_motion` or edit does not reach it. Cheap (a shallow copy);
        closing a view closes nothing.
        """
        base = self._view_of or self
        base._model_revision()   # the view starts with the base's model and revision: it never numbers one itself
        view = copy.copy(base)
        view.project, view._view_of = doc, base
        return view

    def _taps(self) -> tuple[np.ndarray, np.ndarray]:
        from vdub_studio.render.detail import detail_taps

        return detail_taps(int(self.project.params.detail_window))

    def close(self) -> None:
        """Release the random-access reader and the store of prepared frames (a view: nothing)."""
        if self._view_of is not None:
            return
        self._reader.close()
        self._store.close()

    def _model_revision(self) -> int:
        """The revision of the face model in use: bumped when the motion brings another model.

        Values that depend on the model (the geometric residuals) are cached
        under it, so a re-fit never reads a residual of the old model.
        """
        model = self.motion.target_model
        with self._lock:
            if model is not self._model:
                self._model = model
                self._own_weights = np.asarray(self.track.weights(model.names), np.float64)
                self._revision += 1
            return self._revision

    def _stored(self, key):
        """What a prepare pass kept under ``key``: this renderer's store, then the project's cache (or _MISSING)."""
        hit = self._store.get(key, _MISSING)
        if hit is _MISSING and self._kept is not None:
            hit = self._kept.get(key, _MISSING)
        return hit

    def _is_stored(self, key) -> bool:
        return key in self._store or (self._kept is not None and key in self._kept)

    def _cached(self, key, compute, *, keep: bool = False):
        """``compute()`` cached under ``key``: memory first, then what was prepared; ``keep`` stores it there.

        What is kept goes to the project's cache when the renderer has one (a
        later render finds it there), else to this renderer's temporary store.
        """
        with self._lock:
            hit = self._cache.get(key, _MISSING)
        if hit is _MISSING:
            hit = self._stored(key)
            if hit is _MISSING and not keep:
                with self._lock:
                    coming = self._pending.get(key)
                if coming is not None:  # a prepare beside the render reads it in its forward pass
                    coming.wait(timeout=PREPARE_WAIT_S)   # (past that, read here: a seek)
                    hit = self._stored(key)
            if hit is _MISSING:
                hit = compute()
            with self._lock:
                self._cache[key] = hit
        if keep and not self._is_stored(key) and not (self._kept is not None and self._kept.put(key, hit)):
            self._store.put(key, hit)
        return hit

    # --------------------------------------------------------------- pieces
    def synth(self, t: int) -> np.ndarray | None:
        """The synthesised canonical mesh of frame ``t`` (None where the face is unusable).

        The model's mesh for the synthesised weights plus, with
        ``geometry_detail``, the geometric detail of the retrieved frames
        (:meth:`geometry_detail`).
        """
        if not (0 <= t < self.track.n_frames) or not self.track.valid[t]:
            return None
        geo = self.motion.synthesised_geometry(slice(t, t + 1))[0]
        if self.geometry_detail_enabled:
            res = self.geometry_detail(t)
            if res is not None:
                geo = geo + res
        return geo if np.all(np.isfinite(geo)) else None

    def _residual_of(self, j: int) -> np.ndarray | None:
        """What the actor's model does not explain of target frame ``j``'s tracked mesh (cm)."""
        from vdub_studio.render.detail import model_residual

        tr = self.track
        if not (0 <= j < tr.n_frames) or not tr.valid[j] or tr.interpolated[j]:
            return None
        rev = self._model_revision()  # a new model (set_motion after a re-fit) explains the frames differently
        model, w = self._model, self._own_weights[j]

        def compute():
            res = model_residual(tr.canonical[j], w, model)
            return res if np.all(np.isfinite(res)) else None

        return self._cached(("residual", rev, j), compute)

    def _window(self, t: int) -> tuple[tuple[int, ...], np.ndarray]:
        """The retrieved frames around ``t`` over the detail window (-1 outside the shot) and their weights."""
        from vdub_studio.render.detail import window_indices

        taps, weights = self._taps()
        return window_indices(self.motion.retrieval.indices, t, taps), weights

    def geometry_detail(self, t: int) -> np.ndarray | None:
        """Geometric detail of the retrieved frames around ``t``, shape (468, 3), cm (None: none).

        The residual of each retrieved target frame (its tracked mesh minus the
        model's mesh for its own weights, :func:`~vdub_studio.render.detail.model_residual`),
        Gaussian-weighted over the detail window like the appearance detail
        (docs/method.md section 5: the detail the model does not explain, in geometry and
        in appearance), without its part along the inner-lip gap
        (:func:`~vdub_studio.render.detail.keep_opening`): the opening stays the
        synthesised one, so closures stay closed and the mouth opens as the dubber's.
        """
        from vdub_studio.render.detail import blend_residuals, keep_opening

        key, weights = self._window(t)
        res = blend_residuals((self._residual_of(j) if j >= 0 else None for j in key), weights)
        return None if res is None else keep_opening(res)

    def _detail_box(self) -> tuple[int, int, int, int]:
        """The texels the mouth render reads (:func:`~vdub_studio.render.mouth.texel_box`): detail is kept there only."""
        from vdub_studio.render.mouth import mouth_triangles, texel_box

        if self._box is None:
            ts = self.appearance.texture_space
            box = texel_box(ts.texel_coords, mouth_triangles(ts.triangles, self.appearance.mouth_weight), ts.size)
            self._box = box if box is not None else (0, 0, ts.size, ts.size)
        return self._box

    def _detail_of(self, j: int, *, keep: bool = False) -> np.ndarray | None:
        """Detail ratio of target frame ``j`` (what albedo x shading does not explain), in :meth:`_detail_box`."""
        tr = self.track
        if not tr.valid[j] or tr.interpolated[j]:
            return None
        return self._cached(("detail", j), lambda: self._compute_detail(j), keep=keep)

    def _compute_detail(self, j: int) -> np.ndarray:
        from vdub_studio.render.lighting import normalize
        from vdub_studio.render.mouth import camera_normals, detail_ratio, mouth_opening
        from vdub_studio.render.raster import rasterise
        from vdub_studio.render.texture import face_crop, unwrap

        tr = self.track
        ts = self.appearance.texture_space
        rgb = self._reader.frame(j)   # the reader serialises its callers (not under the renderer's lock:
        # a prepare pass decoding beside the render must not hold up its cache)
        # unwrap from the face's box only: the cost follows the face, not the frame
        face, v_box = face_crop(rgb, tr.landmarks[j, :len(ts.uv)])
        raster = rasterise(v_box, ts.triangles, width=face.shape[1], height=face.shape[0])
        box = self._detail_box()
        x0, y0, x1, y1 = box
        sl = np.s_[y0:y1, x0:x1]
        tex, valid = unwrap(face, v_box, ts, raster=raster, box=box)
        valid &= ~np.isin(ts.triangle[sl], np.flatnonzero(mouth_opening(ts.triangles)))
        nrm = normalize(ts.sample(camera_normals(tr.canonical[j], ts.triangles, tr.rotation[j]), box=box))
        return detail_ratio(tex, valid, self.appearance.albedo[sl], nrm, self.appearance.lighting(j))

    def detail(self, t: int) -> np.ndarray | None:
        """Detail of the retrieved frames around ``t``, Gaussian-weighted over the detail window."""
        # the retrieval often holds a frame: equal windows of indices share one smoothed detail
        key, weights = self._window(t)
        return self._cached(("smoothed", key), lambda: self._smooth_detail(key, weights))

    def _smooth_detail(self, key: tuple[int, ...], weights: np.ndarray) -> np.ndarray | None:
        from vdub_studio.render.detail import blend_details

        return blend_details((self._detail_of(j) if j >= 0 else None for j in key), weights,
                             size=self.appearance.texture_space.size, box=self._detail_box())

    def teeth(self):
        """The teeth proxies of the shot, from the frame that shows the teeth best (built on first use).

        The editor may choose that frame (the document's ``teeth_frame``).
        """
        from vdub_studio.render.interior_teeth import best_teeth_frame, build_teeth_model

        chosen = self.project.teeth_frame
        with self._lock:
            if chosen not in self._teeth:
                k = best_teeth_frame(self.track, self._reader) if chosen is None else chosen
                self._teeth[chosen] = build_teeth_model(self.track, self._reader.frame(int(k)), int(k))
            return self._teeth[chosen]

    def drop_teeth(self) -> None:
        """Forget the teeth proxies (the editor chose another teeth frame); rebuilt on first use."""
        with self._lock:
            self._teeth.clear()

    def interior_source(self, t: int, synth_canonical: np.ndarray) -> int:
        """The target frame whose inner mouth fills frame ``t`` (:func:`~vdub_studio.render.interior.interior_source`)."""
        from vdub_studio.render.interior import interior_source

        tr = self.track
        return interior_source(int(self.motion.retrieval.indices[t]), synth_canonical, tr.canonical, tr.valid, t=t)

    def interior(self, t: int, synth_px: np.ndarray, synth_canonical: np.ndarray):
        """The ``interior`` fill of frame ``t`` for :func:`~vdub_studio.render.mouth.render_mouth`.

        Mode ``retrieved`` (the default) warps the inner mouth of the retrieved
        frame ``i(t)`` into the synthesised opening; ``proxies`` draws the teeth
        billboards and the cavity.
        """
        from vdub_studio.render.interior import interior_fill
        from vdub_studio.render.interior_teeth import inner_lip_polygon
        from vdub_studio.core.face_geometry import inner_lip_gap

        tr = self.track
        mode = self.project.params.interior_mode
        opening = float(inner_lip_gap(synth_canonical))
        poly = inner_lip_polygon(synth_px)
        if mode == "proxies":
            return interior_fill(synth_inner_lip_px=poly, opening=opening, mode="proxies", teeth=self.teeth(),
                                 synth_canonical=synth_canonical, rotation=tr.rotation[t], scale=float(tr.scale[t]),
                                 translation=tr.translation[t])
        j = self.interior_source(t, synth_canonical)
        crop, poly_j, luma_j = self._interior_of(j)
        return interior_fill(synth_inner_lip_px=poly, opening=opening, mode="retrieved", retrieved_frame=crop,
                             retrieved_inner_lip_px=poly_j, retrieved_opening=float(inner_lip_gap(tr.canonical[j])),
                             retrieved_luma=luma_j)

    def _interior_of(self, j: int, *, keep: bool = False) -> tuple[np.ndarray, np.ndarray, float]:
        """What the interior fill reads of target frame ``j``, cached: its mouth crop, polygon and surround brightness.

        The crop (:func:`~vdub_studio.render.interior.retrieved_crop`) draws
        the same interior as the whole frame, and spares decoding ``j`` again.
        """
        from vdub_studio.render.interior import retrieved_crop, surround_luma
        from vdub_studio.render.interior_teeth import inner_lip_polygon

        def compute():
            rgb_j = self._reader.frame(j)   # the reader serialises its callers
            crop, poly = retrieved_crop(rgb_j, inner_lip_polygon(self.track.landmarks[j]))
            return crop, poly, float(surround_luma(crop, poly))

        return self._cached(("interior", j), compute, keep=keep)

    def prepare(self, start: int = 0, stop: int | None = None, *, progress: Progress | None = None,
                registered: threading.Event | None = None) -> int:
        """Read, in one forward pass, every target frame that rendering frames ``[start, stop)`` draws on.

        The retrieved frames' detail and interior crops (:meth:`detail`,
        :meth:`interior`) come from target frames anywhere in the shot. Read
        one by one while rendering, each is a random access: a seek and a
        decode from the keyframe before it, of a whole frame, often several
        times over (at 1080p this cost more than the render and the encode
        together; docs/benchmarks.md). Here they are read in increasing order
        (the reader decodes forward, and converts only the frames wanted), and
        what the render takes from them is kept for the export: the detail in
        the mouth's texel box and the interior's mouth crop, not the frames,
        in the project's cache (:class:`~vdub_studio.pipeline.frame_store.KeptFrames`,
        so that a later render reads nothing) or, without one, in a temporary file
        (:class:`~vdub_studio.pipeline.frame_store.FrameStore`): the memory this
        takes does not grow with the number of frames read.

        Parameters
        ----------
        start, stop : int
            The frames to be rendered (``stop=None``: to the end of the shot).
        progress : Progress, optional
        registered : threading.Event, optional
            Set once the frames this pass reads are known: from then on a
            render running beside it waits for those instead of reading them
            itself (:meth:`prepare_beside`).

        Returns
        -------
        int
            The number of target frames read.
        """
        progress = progress or null_progress()
        n = self.track.n_frames
        stop = n if stop is None else min(int(stop), n)
        driven = self.driven
        retrieved = self.project.params.interior_mode != "proxies"
        need_detail: set[int] = set()
        need_interior: set[int] = set()
        for t in range(max(int(start), 0), stop):
            if not driven[t] or self.strength_at(t) <= 0:
                continue
            x = self.synth(t)
            if x is None:
                continue
            need_detail.update(j for j in self._window(t)[0] if j >= 0)
            if retrieved:
                need_interior.add(self.interior_source(t, x))
        tr = self.track
        need_detail = {j for j in need_detail if tr.valid[j] and not tr.interpolated[j]
                       and not self._is_stored(("detail", j))}
        need_interior = {j for j in need_interior if not self._is_stored(("interior", j))}
        order = sorted(need_detail | need_interior)
        events = {}
        with self._lock:
            for j in order:
                for kind, need in (("detail", need_detail), ("interior", need_interior)):
                    if j in need:
                        events[(kind, j)] = self._pending.setdefault((kind, j), threading.Event())
        if registered is not None:
            registered.set()
        try:
            for k, j in enumerate(order):
                if j in need_detail:
                    self._detail_of(j, keep=True)
                    self._arrived(("detail", j))
                if j in need_interior:
                    self._interior_of(j, keep=True)
                    self._arrived(("interior", j))
                progress.update(k + 1, len(order), "reading the retrieved frames")
        finally:  # whatever was not read is computed by whoever needs it
            for key in events:
                self._arrived(key)
        return len(order)

    def _arrived(self, key) -> None:
        with self._lock:
            ev = self._pending.pop(key, None)
        if ev is not None:
            ev.set()

    def prepare_beside(self, start: int = 0, stop: int | None = None) -> "BackgroundPrepare":
        """:meth:`prepare` on a thread of its own, while the export renders.

        The render of a frame that needs a retrieved frame the pass has not
        reached yet waits for it (a forward decode), rather than seeking for
        it; frames that need nothing ahead render at once. ``close()`` the
        result (it stops the pass). A pass that fails leaves its frames to the
        render, which reads them itself (and raises if it cannot).
        """
        return BackgroundPrepare(self, start, stop)

    def drop_prepared(self) -> None:
        """Forget what :meth:`prepare` read into this renderer and everything cached in memory.

        What it kept in the project's cache stays there (keyed by content, it is never stale):
        the next :meth:`prepare` finds it and reads nothing.
        """
        with self._lock:
            self._store.clear()
            self._cache.clear()

    @property
    def memory_bytes(self) -> int:
        """Bytes the renderer's cache holds in memory (bounded by :data:`CACHE_BYTES`)."""
        with self._lock:
            return int(self._cache.currsize)

    # --------------------------------------------------------------- frame
    def render(self, t: int, rgb: np.ndarray) -> RenderedFrame:
        """Frame ``t`` with the synthesised mouth (the original where nothing changes)."""
        f = np.asarray(rgb)
        got = self.render_patch(t, lambda box: f[box[1]:box[3], box[0]:box[2]], f.shape[:2])
        if got is None:
            return RenderedFrame(rgb)
        p, poly = got
        x0, y0, x1, y1 = p.roi
        out = f.copy()
        out[y0:y1, x0:x1] = p.patch
        return RenderedFrame(out, p.roi, p.roi_region, poly)

    def render_patch(self, t: int, read, frame_size: tuple[int, int], *, deep=None):
        """The box of frame ``t`` that the synthesised mouth changes, from an injected frame source.

        Parameters
        ----------
        t : int
        read : callable
            ``read((x0, y0, x1, y1)) -> (y1 - y0, x1 - x0, 3) uint8`` RGB pixels of
            frame ``t`` (see :func:`~vdub_studio.render.mouth.render_mouth_patch`).
        frame_size : (height, width)
        deep : callable, optional
            The same box at the source's depth (``uint16`` or ``float32``), for a
            source deeper than 8 bits: the mouth is rendered and blended at that
            depth and the patch comes back in its type (the occluder test still
            reads ``read``).

        Returns
        -------
        (MouthPatch, ndarray (20, 2)) or None
            The rendered box and the rendered inner-lip contour in pixels; None
            where the frame stays the original.
        """
        from vdub_studio.core.face_geometry import INNER_LIPS
        from vdub_studio.render.mouth import camera_normals, project, render_mouth_patch

        driven = self.driven
        strength = self.strength_at(t)
        if strength <= 0 or not (0 <= t < len(driven)) or not driven[t]:
            return None
        x = self.synth(t)
        if x is None:
            return None
        tr = self.track
        tris = self.appearance.texture_space.triangles
        sv = project(x, tr.rotation[t], tr.scale[t], tr.translation[t])
        # render_mouth moves the lips ``strength`` of the way: the interior fills that opening, not the full one
        sv_mix, x_mix = sv, x
        if strength < 1.0:
            ov_all = np.asarray(tr.landmarks[t, :len(x)], np.float64)
            sv_mix = ov_all + strength * (np.asarray(sv, np.float64) - ov_all)
            cx = np.asarray(tr.canonical[t], np.float64)
            x_mix = cx + strength * (np.asarray(x, np.float64) - cx)
        out = render_mouth_patch(
            read if deep is None else deep, frame_size,
            original_vertices_px=tr.landmarks[t, :len(x)],
            synth_vertices_px=sv,
            synth_normals=camera_normals(x, tris, tr.rotation[t]),
            texture_space=self.appearance.texture_space,
            albedo=self.appearance.albedo,
            sh=self.appearance.lighting(t),
            mouth_weight=self.appearance.mouth_weight,
            detail=self.detail(t),
            feather_px=float(self.project.params.feather_radius),
            strength=strength,
            color_match=None if self.project.params.seam_color_match == "none" else self.project.params.seam_color_match,
            interior=self.interior(t, sv_mix, x_mix),
        )
        lips = list(INNER_LIPS)
        ov = np.asarray(tr.landmarks[t, lips, :2], np.float64)
        # render_mouth moves the geometry ``strength`` of the way
        poly = ov + strength * (np.asarray(sv[lips, :2], np.float64) - ov)
        if self.footage is not None:   # a hand or a microphone in front of the mouth stays in front
            out = self._keep_occluder(t, read, frame_size, out, deep=deep)
        return out, poly

    def _keep_occluder(self, t: int, read, frame_size: tuple[int, int], patch, *, deep=None):
        """``patch`` with what covers the mouth in frame ``t`` put back as it was, and left out of its region."""
        from dataclasses import replace

        occ = self.footage.occluder(t, read, self.project.params, frame_size=frame_size)
        if occ is None:   # nothing was read
            return patch
        # read the patch's box last: a box reader keeps the last box it read (pipeline/frame_edit.py)
        orig = np.asarray((read if deep is None else deep)(patch.roi))
        x0, y0, x1, y1 = patch.roi
        keep = occ.full(tuple(frame_size))[y0:y1, x0:x1]
        if not keep.any():
            return patch
        out = np.array(patch.patch, copy=True)
        out[keep] = orig[keep]
        return replace(patch, patch=out, roi_region=np.asarray(patch.roi_region) & ~keep)


#: Longest a render waits for a frame a prepare pass beside it is to read, before reading it itself.
PREPARE_WAIT_S = 120.0


class BackgroundPrepare:
    """A :meth:`ShotRenderer.prepare` pass running on its own thread (see :meth:`ShotRenderer.prepare_beside`)."""

    def __init__(self, renderer: ShotRenderer, start: int, stop: int | None) -> None:
        self._progress = Progress()   # its own cancel token: close() stops the pass at the next frame it reads
        self._error: BaseException | None = None
        self._ready = threading.Event()   # the pending frames are registered: the render may start
        self._renderer = renderer
        self._thread = threading.Thread(target=self._run, args=(start, stop), name="vdub-prepare", daemon=True)
        self._thread.start()
        self._ready.wait(timeout=60)

    def _run(self, start: int, stop: int | None) -> None:
        try:
            self._renderer.prepare(start, stop, progress=self._progress, registered=self._ready)
        except Cancelled:
            pass
        except Exception as exc:   # the render reads what the pass did not
            self._error = exc
        finally:
            self._ready.set()

    @property
    def error(self) -> BaseException | None:
        """What failed in the pass (the render then read those frames itself, and raised if it could not)."""
        return self._error

    def close(self) -> None:
        """Stop the pass (if it still runs) and wait for it."""
        self._progress.cancel()
        self._thread.join(timeout=30)
