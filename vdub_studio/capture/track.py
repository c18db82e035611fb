"""The face capture stage: frames in, a :class:`~vdub_studio.core.performance.FaceTrack` out.

Per frame, MediaPipe's FaceLandmarker (VIDEO mode) gives every face's 478
landmarks, 52 blendshape scores and a facial transformation matrix. The stage
then

1. keeps one face (:func:`~vdub_studio.capture.select.choose_face`): the one
   asked for, else the speaking one when the clip's dialogue is given
   (:func:`~vdub_studio.capture.speaker.speaking_face`), else the largest;
2. rates each frame's face with a confidence in [0, 1] and marks frames
   below ``min_confidence`` (or without the face) invalid;
3. interpolates gaps of at most ``max_gap_s`` and leaves longer ones invalid
   (the renderer passes those frames through untouched);
4. smooths landmarks and blendshapes with a zero-lag filter over each run of
   valid frames (``raw_landmarks`` keeps the tracker's output);
5. normalises the pose: a weighted similarity Procrustes on the bundle's rigid
   landmarks maps each frame onto the canonical mesh.

Confidence
----------
MediaPipe drops faces whose presence score is below its threshold but does not
report the score itself, so the stage derives one from geometry, as the
product of three factors, each 1 for a clean frame:

- *shape*: the weighted RMS residual ``r`` (cm) of the rigid-point Procrustes
  fit, ``exp(-(r / FIT_SCALE_CM)^2 / 2)`` -- a misfit face is not a rigid copy
  of the canonical one;
- *jump*: the median distance ``d`` (cm) of the rigid points from the median
  of the four neighbouring frames (so uniform motion of any speed costs
  nothing, and a single wild frame does not taint its neighbours),
  ``exp(-(d / JUMP_SCALE_CM)^2 / 2)``;
- *inside*: the fraction ``q`` of the 468 mesh landmarks inside the frame,
  ``clip((q - 0.5) / 0.4, 0, 1)``.

Interpolated frames keep the confidence of what the tracker saw there (0 when
it saw no face).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path

import av
import numpy as np

from vdub_studio.capture.canonical import CanonicalMesh, canonical_mesh
from vdub_studio.capture.landmarker import N_BLENDSHAPES, N_LANDMARKS, Detections, VideoLandmarker
from vdub_studio.capture.models import face_landmarker_path
from vdub_studio.capture.procrustes import Similarity, fit_similarity
from vdub_studio.capture.region import RegionTracker
from vdub_studio.capture.select import FaceChoice, boxes_of, choose_face
from vdub_studio.capture.temporal import TemporalFilter, interpolate_gaps, short_gaps
from vdub_studio.core.errors import NoFaceError, VdubError
from vdub_studio.core.face_geometry import N_VERTICES
from vdub_studio.core.performance import ARKIT_NAMES, FaceTrack
from vdub_studio.core.progress import Progress, null_progress
from vdub_studio.media.decode import frame_to_rgb

#: Version of the capture stage's output; bump when the same input gives a different track.
STAGE_VERSION = 2   # 2: tracking on a square around each face (capture.region)

FIT_SCALE_CM = 1.0
JUMP_SCALE_CM = 0.8
DEFAULT_FILTER = TemporalFilter()


def _pose(mesh: CanonicalMesh, pixels: np.ndarray) -> Similarity:
    """Canonical -> pixel similarity per frame, fitted on the rigid points."""
    ids = mesh.procrustes_ids
    return fit_similarity(mesh.vertices[ids], pixels[:, ids], mesh.procrustes_weights)


def _jump_cm(rigid: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """How far (cm) each frame's rigid points lie from what their neighbours predict.

    The prediction is the median of frames t-2, t-1, t+1 and t+2 (the mean of
    t-1 and t+1 next to the ends): it equals frame t under uniform motion of
    any speed, and one wild frame spoils neither its neighbours' predictions
    nor, therefore, their confidence. Frames without the needed neighbours
    score 0.
    """
    f = len(rigid)
    pred = np.full_like(rigid, np.nan)
    if f >= 3:
        pred[1:-1] = 0.5 * (rigid[:-2] + rigid[2:])
    if f >= 5:
        pred[2:-2] = np.median(np.stack([rigid[:-4], rigid[1:-3], rigid[3:-1], rigid[4:]]), axis=0)
    d = np.median(np.linalg.norm(rigid - pred, axis=-1), axis=-1) / scale
    return np.where(np.isfinite(d), d, 0.0)


def frame_confidence(mesh: CanonicalMesh, pixels: np.ndarray, present: np.ndarray, width: int,
                     height: int) -> np.ndarray:
    """Per-frame confidence in [0, 1] of the tracked face (see the module docstring).

    Parameters
    ----------
    mesh : CanonicalMesh
    pixels : ndarray, shape (f, >=468, 3)
        Pixel landmarks (NaN where no face).
    present : ndarray, shape (f,), bool
        Frames with a face.
    width, height : int
        Frame size.

    Returns
    -------
    ndarray, shape (f,), float32
        0 where no face.
    """
    f = len(present)
    conf = np.zeros(f, np.float32)
    if not present.any():
        return conf
    pts = pixels[:, :N_VERTICES]
    sim = _pose(mesh, pts)
    fit = np.exp(-0.5 * (np.nan_to_num(sim.residual, nan=np.inf) / FIT_SCALE_CM) ** 2)
    jump = _jump_cm(pts[:, mesh.procrustes_ids, :2], sim.scale)
    jumpc = np.exp(-0.5 * (jump / JUMP_SCALE_CM) ** 2)
    x, y = pts[..., 0], pts[..., 1]
    with np.errstate(invalid="ignore"):
        q = ((x >= 0) & (x <= width) & (y >= 0) & (y <= height)).mean(axis=1)
    inside = np.clip((q - 0.5) / 0.4, 0.0, 1.0)
    conf[present] = (fit * jumpc * inside)[present]
    return np.clip(conf, 0.0, 1.0)


def _orthonormalise(m: np.ndarray) -> np.ndarray:
    """Replace the 3x3 blocks of 4x4 matrices by their nearest rotations.

    MediaPipe's facial transformation matrices are rigid; linear interpolation
    across a gap shrinks their rotation block slightly, which this undoes.
    """
    out = m.copy()
    u, _, vt = np.linalg.svd(m[:, :3, :3])
    out[:, :3, :3] = u @ vt
    return out


def _hold_nearest(values: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Give every invalid frame the values of the nearest valid frame (earlier on ties)."""
    out = np.array(values, copy=True)
    idx = np.flatnonzero(valid)
    if idx.size == 0 or idx.size == len(valid):
        return out
    t = np.arange(len(valid))
    pos = np.clip(np.searchsorted(idx, t), 1, idx.size - 1) if idx.size > 1 else np.zeros(len(t), int)
    left, right = idx[np.maximum(pos - 1, 0)], idx[pos]
    nearest = np.where(np.abs(t - left) <= np.abs(right - t), left, right)
    out[~valid] = out[nearest[~valid]]
    return out


def _collect(frames: Iterable[tuple[int, object]], lm: RegionTracker | VideoLandmarker, fps: float, width: int,
             height: int, n_frames: int | None, progress: Progress) -> tuple[list[int], list[Detections]]:
    """Every frame's detections in pixels (a :class:`RegionTracker` gives them so; a whole-frame
    landmarker's normalised ones are scaled)."""
    indices: list[int] = []
    dets: list[Detections] = []
    last_index, last_ts = -1, -1
    scale = np.array([width, height, width], np.float32)
    whole = isinstance(lm, VideoLandmarker)
    for n, item in enumerate(frames):
        try:
            index, frame = item
        except (TypeError, ValueError):
            raise ValueError("frames must yield (index, rgb) pairs") from None
        index = int(index)
        if index <= last_index:
            raise ValueError(f"frame indices must increase, got {index} after {last_index}")
        if not isinstance(frame, av.VideoFrame):
            frame = np.asarray(frame)
            if frame.shape != (height, width, 3) or frame.dtype != np.uint8:
                raise ValueError(
                    f"frame {index} is {frame.dtype} {frame.shape}, expected uint8 ({height}, {width}, 3)"
                )
        elif (frame.width, frame.height) != (width, height):
            raise ValueError(f"frame {index} is {frame.width}x{frame.height}, expected {width}x{height}")
        ts = max(int(round(index * 1000.0 / fps)), last_ts + 1)
        if whole:
            det = lm.detect(frame if isinstance(frame, np.ndarray) else frame_to_rgb(frame), ts)
            if det.count:
                det = Detections(det.landmarks * scale, det.blendshapes, det.transforms)
        else:
            det = lm.detect(frame, ts)
        indices.append(index)
        dets.append(det)
        last_index, last_ts = index, ts
        if n_frames:
            progress.update(min(n + 1, n_frames), n_frames, "tracking faces")
        else:
            progress.check()
    return indices, dets


def track_faces(
    frames: Iterable[tuple[int, np.ndarray]],
    *,
    fps: float,
    width: int,
    height: int,
    model_path: str | os.PathLike | None = None,
    face: FaceChoice = None,
    max_faces: int = 3,
    max_gap_s: float = 0.25,
    filter: TemporalFilter | None = DEFAULT_FILTER,
    min_confidence: float = 0.5,
    n_frames: int | None = None,
    source: str = "the frames",
    speech: np.ndarray | None = None,
    speaker: dict | None = None,
    progress: Progress | None = None,
    regions: bool = True,
) -> FaceTrack:
    """Capture one face through a clip.

    Parameters
    ----------
    frames : iterable of (int, ndarray or av.VideoFrame)
        ``(index, frame)`` pairs with increasing timeline indices: RGB uint8
        frames of shape ``(height, width, 3)`` (as yielded by
        ``vdub_studio.media.iter_frames``), or decoded frames of that size in
        their own pixel format (``vdub_studio.media.decode.iter_video_frames``;
        only what the tracker looks at is converted). Frames are consumed one at a time.
    fps : float
        Timeline frame rate (for timestamps and the time-based options).
    width, height : int
        Frame size in pixels.
    model_path : path, optional
        The FaceLandmarker bundle; resolved by
        :func:`~vdub_studio.capture.models.face_landmarker_path` by default.
    face : None, int, (x, y) or (frame, x, y)
        Which face to capture when several are visible (see
        :data:`~vdub_studio.capture.select.FaceChoice`); default the largest.
    max_faces : int
        How many faces the tracker looks for per frame (``face_count`` counts up to it).
    max_gap_s : float
        Gaps of invalid frames up to this long (seconds) are interpolated.
    filter : TemporalFilter or None
        Zero-lag smoothing of landmarks and blendshapes; None to keep them raw.
    min_confidence : float
        Frames whose confidence (see the module docstring) is lower are invalid.
    n_frames : int, optional
        Expected number of frames: used for progress, and the track is padded
        with invalid frames to this length.
    source : str
        Name of the input in error messages.
    speech : ndarray, shape (f,), optional
        The clip's own dialogue loudness per frame
        (:func:`~vdub_studio.capture.face_select.loudness_envelope`). With it and
        ``face=None``, a clip showing several faces follows the speaking one
        (:func:`~vdub_studio.capture.speaker.speaking_face`) instead of the largest.
    speaker : dict, optional
        Filled, when the speaking face was chosen, with ``face`` (its index from
        the left), ``scores`` (every face's) and ``choice`` (the ``(frame, x, y)`` followed).
    progress : Progress, optional
        Updated once per frame.
    regions : bool
        Track each face on a square around it (:class:`~vdub_studio.capture.region.RegionTracker`,
        the default); False gives every frame whole to MediaPipe (the reference the
        region tracking is tested against).

    Returns
    -------
    FaceTrack
        Every field filled. Geometry (``landmarks``, ``canonical``, the pose
        and ``transforms``) is NaN on invalid frames, ``raw_landmarks`` on
        frames without the face; ``blendshapes`` stay finite in [0, 1] and hold
        the nearest valid frame's weights across invalid frames. ``rotation`` includes the
        axis change from the canonical frame (y up, z towards the viewer) to
        pixels (y down, z away), so a frontal face has ``rotation ~= diag(1, -1, -1)``.

    Raises
    ------
    NoFaceError
        If no frame shows a face.
    ValueError
        If the frames or options are malformed.
    """
    progress = progress or null_progress()
    if not fps > 0:
        raise ValueError(f"fps must be positive, got {fps}")
    if width <= 0 or height <= 0:
        raise ValueError(f"frame size must be positive, got {width}x{height}")
    if max_gap_s < 0:
        raise ValueError(f"max_gap_s must be >= 0, got {max_gap_s}")
    if not 0.0 <= min_confidence <= 1.0:
        raise ValueError(f"min_confidence must be in [0, 1], got {min_confidence}")
    model = face_landmarker_path(explicit=model_path)
    mesh = canonical_mesh(model)
    tracker = RegionTracker(model, max_faces=max_faces, mesh=mesh) if regions else VideoLandmarker(model, max_faces=max_faces)
    with tracker as lm:
        indices, dets = _collect(frames, lm, float(fps), int(width), int(height), n_frames, progress)
    f = max((indices[-1] + 1) if indices else 0, int(n_frames or 0))
    if face is None and speech is not None:
        face = _speaking_face(indices, dets, f, np.asarray(speech, np.float64), speaker)
    return assemble_track(indices, dets, n_frames=f, fps=float(fps), width=int(width), height=int(height),
                          mesh=mesh, face=face, max_gap_s=max_gap_s, filter=filter,
                          min_confidence=min_confidence, source=source)


def _speaking_face(indices: list[int], dets: list[Detections], n_frames: int, speech: np.ndarray,
                   report: dict | None) -> FaceChoice:
    """The ``(frame, x, y)`` choice of the speaking face, or None (the largest) with fewer than two faces."""
    from vdub_studio.capture.speaker import FaceSurvey, speaking_face
    from vdub_studio.core.face_geometry import inner_lip_gap

    boxes: list[np.ndarray] = [np.zeros((0, 4))] * n_frames
    gaps: list[np.ndarray] = [np.zeros(0)] * n_frames
    for i, d in zip(indices, dets):
        if d.count:
            pts = np.asarray(d.landmarks[:, :N_VERTICES], np.float64)
            boxes[i] = boxes_of(pts)
            gaps[i] = np.atleast_1d(inner_lip_gap(pts, up=(0.0, -1.0, 0.0)))
    survey = FaceSurvey(boxes, gaps)
    if survey.faces_seen < 2:
        return None
    pick = speaking_face(survey, speech)
    if report is not None and pick.face is not None:
        scores = [None if not np.isfinite(v) else round(float(v), 4) for v in pick.scores]
        report.update(face=int(np.nanargmax(np.asarray(pick.scores, float))), scores=scores,
                      choice=list(pick.face), note=pick.note)
    return pick.face


def assemble_track(
    indices: list[int], dets: list[Detections], *, n_frames: int, fps: float, width: int, height: int,
    mesh: CanonicalMesh, face: FaceChoice = None, max_gap_s: float = 0.25,
    filter: TemporalFilter | None = DEFAULT_FILTER, min_confidence: float = 0.5, source: str = "the frames",
) -> FaceTrack:
    """Build the :class:`FaceTrack` from per-frame detections (pixel landmarks).

    The part of :func:`track_faces` after the tracker; exposed so that it can
    be tested on synthetic detections.
    """
    f = n_frames
    per_frame: list[Detections | None] = [None] * f
    for i, d in zip(indices, dets):
        per_frame[i] = d
    face_count = np.array([d.count if d is not None else 0 for d in per_frame], np.int16)
    if not face_count.any():
        raise NoFaceError(f"no face found in {source}")
    empty = np.zeros((0, 4))
    boxes = [boxes_of(d.landmarks[:, :N_VERTICES]) if d is not None and d.count else empty for d in per_frame]
    if face is not None and not isinstance(face, (int, np.integer)) and len(tuple(face)) in (2, 3):
        x, y = (float(v) for v in tuple(face)[-2:])
        if not (0 <= x < width and 0 <= y < height):
            raise VdubError(f"the face pixel {x:g},{y:g} is outside the {width}x{height} frame of {source}")
    try:
        chosen = choose_face(boxes, face=face)
    except ValueError as exc:
        raise VdubError(f"{exc} in {source} (faces count from 0, from the left)") from None

    raw = np.full((f, N_LANDMARKS, 3), np.nan, np.float32)
    blend = np.full((f, N_BLENDSHAPES), np.nan, np.float32)
    mats = np.full((f, 4, 4), np.nan, np.float32)
    present = chosen >= 0
    for t in np.flatnonzero(present):
        d, j = per_frame[t], chosen[t]
        raw[t], blend[t], mats[t] = d.landmarks[j], d.blendshapes[j], d.transforms[j]

    confidence = frame_confidence(mesh, raw, present, width, height)
    tracked = present & (confidence >= min_confidence)
    gaps = short_gaps(tracked, int(np.floor(max_gap_s * fps + 1e-9)))
    interpolated = np.zeros(f, bool)
    for a, b in gaps:
        interpolated[a:b] = True
    valid = tracked | interpolated

    keep = tracked[:, None, None]
    lms = interpolate_gaps(np.where(keep, raw, np.nan), gaps)
    bs = interpolate_gaps(np.where(tracked[:, None], blend, np.nan), gaps)
    tr = interpolate_gaps(np.where(keep, mats, np.nan), gaps)
    if interpolated.any():
        tr[interpolated] = _orthonormalise(tr[interpolated])
    if filter is not None:
        lms = filter.apply(lms, valid, fps)
        bs = filter.apply(bs, valid, fps)
    bs = np.clip(bs, 0.0, 1.0)

    sim = _pose(mesh, lms[:, :N_VERTICES])
    canon = sim.invert(lms[:, :N_VERTICES])
    inv = ~valid
    for arr in (lms, tr, canon, sim.rotation, sim.scale, sim.translation):
        arr[inv] = np.nan
    bs = _hold_nearest(bs, valid)
    return FaceTrack(
        fps=fps, width=width, height=height,
        landmarks=lms, raw_landmarks=raw, blendshapes=bs, transforms=tr,
        valid=valid, interpolated=interpolated, confidence=confidence,
        canonical=canon, rotation=sim.rotation, scale=sim.scale, translation=sim.translation,
        face_count=face_count, blendshape_names=ARKIT_NAMES,
    )


def find_faces(rgb: np.ndarray, *, model_path: str | os.PathLike | None = None, max_faces: int = 5) -> np.ndarray:
    """Boxes of the faces in one frame, left to right, for letting the user pick one.

    The order is the one ``track_faces(face=i)`` counts in, and the centre of a
    box, with its frame index, makes a ``face=(frame, x, y)`` choice.

    Parameters
    ----------
    rgb : ndarray, shape (h, w, 3), uint8
        The frame.
    model_path : path, optional
        The FaceLandmarker bundle (resolved by default).
    max_faces : int
        The most faces to look for.

    Returns
    -------
    ndarray, shape (k, 4), float32
        ``(x0, y0, x1, y1)`` in pixels of the 468 mesh landmarks of each face.
    """
    rgb = np.asarray(rgb)
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise ValueError(f"expected an RGB uint8 frame of shape (h, w, 3), got {rgb.dtype} {rgb.shape}")
    h, w = rgb.shape[:2]
    model = face_landmarker_path(explicit=model_path)
    with VideoLandmarker(model, max_faces=max_faces) as lm:
        det = lm.detect(rgb, 0)
    if not det.count:
        return np.zeros((0, 4), np.float32)
    boxes = boxes_of(det.landmarks[:, :N_VERTICES] * np.float32([w, h, w]))
    order = np.argsort((boxes[:, 0] + boxes[:, 2]) / 2, kind="stable")
    return boxes[order].astype(np.float32)


def _pyav_frames(path: Path) -> tuple[float, int, int, int, Iterable[tuple[int, np.ndarray]]]:
    """Fallback decoder: (fps, width, height, n_frames, frames) straight from PyAV."""
    import av

    from vdub_studio.core.errors import MediaError

    try:
        container = av.open(str(path))
    except (av.FFmpegError, OSError) as exc:
        raise MediaError(f"cannot open {path}: {exc}") from None
    if not container.streams.video:
        container.close()
        raise MediaError(f"{path} has no video stream")
    stream = container.streams.video[0]
    stream.thread_type = "AUTO"
    rate = stream.average_rate or stream.guessed_rate or 25
    n = int(stream.frames or 0)

    def gen():
        with container:
            for i, frame in enumerate(container.decode(stream)):
                yield i, np.ascontiguousarray(frame.to_ndarray(format="rgb24"))

    return float(rate), stream.codec_context.width, stream.codec_context.height, n, gen()


def track_clip(path: str | os.PathLike, *, progress: Progress | None = None,
               decode_ahead: Callable[[Iterator], Iterator] | None = None, **kw) -> FaceTrack:
    """Decode a video file and capture its face.

    Decodes on the clip's constant-rate timeline with
    ``vdub_studio.media.decode.iter_video_frames`` (frames kept in their own
    pixel format for the region tracker; ``iter_frames`` for a rotated clip or
    ``regions=False``) when available, else directly with PyAV.

    Parameters
    ----------
    path : path-like
        A video file.
    progress : Progress, optional
    decode_ahead : callable, optional
        Wraps the iterator of decoded frames, for example
        ``vdub_studio.pipeline.streams.prefetch`` (decoding on a thread of its own,
        a few frames ahead, so that it overlaps the tracking on a second core).
    **kw
        Options of :func:`track_faces` (``model_path``, ``face``, ``max_gap_s``, ...).

    Returns
    -------
    FaceTrack

    Raises
    ------
    NoFaceError
        ``"no face found in <file>"`` when no frame shows a face.
    MediaError
        When the file cannot be decoded.
    """
    path = Path(path)
    progress = progress or null_progress()
    try:
        from vdub_studio.media import iter_frames, probe
    except ImportError:
        iter_frames = probe = None
    if iter_frames is not None:
        info = probe(path)
        width, height = info.display_size
        fps, n = float(info.fps), info.timeline_frames
        if kw.get("regions", True) and not info.rotation % 360:
            # decoded frames stay in their own pixel format: the tracker converts only what it looks at
            from vdub_studio.media.decode import iter_video_frames

            frames = iter_video_frames(path)
        else:
            frames = iter_frames(path)
    else:
        fps, width, height, n, frames = _pyav_frames(path)
    kw.setdefault("source", path.name)
    if decode_ahead is not None:
        frames = decode_ahead(frames)
    return track_faces(frames, fps=fps, width=width, height=height, n_frames=n or None,
                       progress=progress, **kw)
