"""A thin, fast wrapper of the MediaPipe Tasks FaceLandmarker (VIDEO mode).

:class:`VideoLandmarker` feeds C-contiguous RGB frames with increasing
millisecond timestamps and returns, per frame, a small :class:`Detections`
of numpy arrays for every face the tracker saw.

MediaPipe's Python result builds one dataclass per landmark (478 per face),
which costs about a millisecond per frame. When the installed ``mediapipe``
exposes the C result structure it is read straight into numpy instead
(``fast=True``); otherwise, or with ``fast=False``, the public API is used.
Both give the same numbers (a test checks it).
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys
import tempfile
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vdub_studio.core.errors import ModelError

N_LANDMARKS = 478
N_BLENDSHAPES = 52


@dataclass(frozen=True)
class Detections:
    """The faces the tracker saw in one frame.

    Attributes
    ----------
    landmarks : ndarray, shape (k, 478, 3), float32
        Normalised landmarks (x, y in [0, 1] of width/height, z relative depth).
    blendshapes : ndarray, shape (k, 52), float32
        Blendshape scores.
    transforms : ndarray, shape (k, 4, 4), float32
        Facial transformation matrices (canonical face to the tracker's camera).
    """

    landmarks: np.ndarray
    blendshapes: np.ndarray
    transforms: np.ndarray

    @property
    def count(self) -> int:
        """Number of faces."""
        return int(self.landmarks.shape[0])


@contextlib.contextmanager
def _native_stderr_captured() -> Iterator[list[str]]:
    """Capture what native code writes to file descriptor 2 (MediaPipe's start-up log).

    MediaPipe prints several lines of informational logging when a graph is
    created, which would litter the command line's progress bars. The text is
    handed back (for an error message) instead of printed; set
    ``VDUB_MEDIAPIPE_LOG=1`` to let it through. One capture at a time in the
    process (:data:`_STDERR_LOCK`): two landmarkers made at once on two threads
    (``dub`` tracks the dubber beside the actor) would otherwise each save
    and restore descriptor 2, and the second restore would leave it pointing
    at the first one's temporary file, so that later errors went nowhere.
    """
    out: list[str] = []
    if os.environ.get("VDUB_MEDIAPIPE_LOG"):
        yield out
        return
    with _STDERR_LOCK:
        try:
            sys.stderr.flush()
            saved = os.dup(2)
        except (OSError, ValueError):  # pragma: no cover - no usable fd 2
            yield out
            return
        with tempfile.TemporaryFile() as tmp:
            os.dup2(tmp.fileno(), 2)
            try:
                yield out
            finally:
                os.dup2(saved, 2)
                os.close(saved)
                tmp.seek(0)
                out.append(tmp.read().decode("utf-8", "replace"))


#: Held while descriptor 2 is redirected (see :func:`_native_stderr_captured`).
_STDERR_LOCK = threading.Lock()


def _struct_dtype(struct, names: tuple[str, ...], fmt: str) -> np.dtype:
    """A numpy view of selected fields of a ctypes structure (by its real offsets)."""
    return np.dtype({
        "names": list(names),
        "formats": [fmt] * len(names),
        "offsets": [getattr(struct, n).offset for n in names],
        "itemsize": ctypes.sizeof(struct),
    })


def _c_records(ptr, count: int, dtype: np.dtype) -> np.ndarray:
    """``count`` records of ``dtype`` at the address of ctypes pointer ``ptr`` (no copy)."""
    addr = ctypes.cast(ptr, ctypes.c_void_p).value
    if not addr or count <= 0:
        return np.zeros(0, dtype)
    buf = (ctypes.c_char * (count * dtype.itemsize)).from_address(addr)
    return np.frombuffer(buf, dtype=dtype, count=count)


def _empty() -> Detections:
    return Detections(
        np.zeros((0, N_LANDMARKS, 3), np.float32),
        np.zeros((0, N_BLENDSHAPES), np.float32),
        np.zeros((0, 4, 4), np.float32),
    )


class VideoLandmarker:
    """FaceLandmarker in VIDEO (or IMAGE) running mode with blendshapes and matrices.

    Parameters
    ----------
    model_path : path
        The verified ``face_landmarker.task`` bundle.
    max_faces : int
        How many faces the tracker may report per frame.
    min_confidence : float
        MediaPipe's detection, presence and tracking thresholds.
    fast : bool
        Read MediaPipe's C result directly when possible.
    video : bool
        VIDEO mode (the default): MediaPipe follows each face from the previous
        frame's landmarks. ``False`` gives IMAGE mode: every call detects
        afresh and keeps no state (used for the occasional whole-frame search
        of :mod:`vdub_studio.capture.region`); its timestamps are ignored.

    Use as a context manager, or call :meth:`close`.
    """

    def __init__(self, model_path: str | Path, *, max_faces: int = 1, min_confidence: float = 0.5,
                 fast: bool = True, video: bool = True) -> None:
        import mediapipe as mp
        from mediapipe.tasks.python import BaseOptions, vision

        if max_faces < 1:
            raise ValueError(f"max_faces must be at least 1, got {max_faces}")
        self._mp = mp
        opts = vision.FaceLandmarkerOptions(
            base_options=BaseOptions(model_asset_path=str(model_path)),
            running_mode=vision.RunningMode.VIDEO if video else vision.RunningMode.IMAGE,
            num_faces=int(max_faces),
            min_face_detection_confidence=min_confidence,
            min_face_presence_confidence=min_confidence,
            min_tracking_confidence=min_confidence,
            output_face_blendshapes=True,
            output_facial_transformation_matrixes=True,
        )
        try:
            with _native_stderr_captured() as log:
                self._lm = vision.FaceLandmarker.create_from_options(opts)
        except (RuntimeError, ValueError) as exc:
            detail = " ".join("".join(log).split())[-300:]
            raise ModelError(f"MediaPipe could not load the face model {model_path}: {exc} {detail}".rstrip()) from None
        self._last_ts = -1
        self._video = bool(video)
        self._fast = None
        if fast:
            try:
                from mediapipe.tasks.python.components.containers import category_c, landmark_c
                from mediapipe.tasks.python.vision import face_landmarker as fl

                self._lm_dtype = _struct_dtype(landmark_c.MpNormalizedLandmarkC, ("x", "y", "z"), "<f4")
                self._score_dtype = _struct_dtype(category_c.MpCategoryC, ("score",), "<f4")
                self._index_dtype = _struct_dtype(category_c.MpCategoryC, ("index",), "<i4")
                self._fast = (self._lm._lib, self._lm._handle, fl.MpFaceLandmarkerResultC)
            except (AttributeError, ImportError):  # pragma: no cover - other mediapipe builds
                self._fast = None

    @property
    def last_timestamp(self) -> int:
        """The timestamp of the last call (-1 before any)."""
        return self._last_ts

    @property
    def uses_fast_path(self) -> bool:
        """Whether results are read from MediaPipe's C structure directly."""
        return self._fast is not None

    def detect(self, rgb: np.ndarray, timestamp_ms: int) -> Detections:
        """Track one frame.

        Parameters
        ----------
        rgb : ndarray, shape (h, w, 3), uint8
            The frame (copied to C-contiguous memory if it is not).
        timestamp_ms : int
            Strictly greater than the previous call's (VIDEO mode; ignored in IMAGE mode).
        """
        if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
            raise ValueError(f"expected an RGB uint8 frame of shape (h, w, 3), got {rgb.dtype} {rgb.shape}")
        ts = int(timestamp_ms)
        if self._video and ts <= self._last_ts:
            raise ValueError(f"timestamp {ts} ms is not after the previous {self._last_ts} ms")
        self._last_ts = ts
        image = self._mp.Image(image_format=self._mp.ImageFormat.SRGB, data=np.ascontiguousarray(rgb))
        if self._fast is not None:
            return self._detect_fast(image, ts)
        res = self._lm.detect_for_video(image, ts) if self._video else self._lm.detect(image)
        k = len(res.face_landmarks)
        if k == 0:
            return _empty()
        lms = np.array([[(p.x, p.y, p.z) for p in face] for face in res.face_landmarks], np.float32)
        bs = np.zeros((k, N_BLENDSHAPES), np.float32)
        for i, cats in enumerate(res.face_blendshapes):
            for c in cats:
                bs[i, c.index] = c.score
        tr = np.zeros((k, 4, 4), np.float32)
        for i, m in enumerate(res.facial_transformation_matrixes):
            tr[i] = m
        return Detections(lms, bs, tr)

    def _detect_fast(self, image, ts: int) -> Detections:
        lib, handle, result_type = self._fast
        res = result_type()
        if self._video:
            lib.MpFaceLandmarkerDetectForVideo(handle, image._image_ptr, None, ts, ctypes.byref(res))
        else:
            lib.MpFaceLandmarkerDetectImage(handle, image._image_ptr, None, ctypes.byref(res))
        try:
            k = int(res.face_landmarks_count)
            if k == 0:
                return _empty()
            lms = np.zeros((k, N_LANDMARKS, 3), np.float32)
            bs = np.zeros((k, N_BLENDSHAPES), np.float32)
            tr = np.zeros((k, 4, 4), np.float32)
            for i in range(k):
                lc = res.face_landmarks[i]
                n = min(int(lc.landmarks_count), N_LANDMARKS)
                rec = _c_records(lc.landmarks, n, self._lm_dtype)
                lms[i, :n, 0] = rec["x"]
                lms[i, :n, 1] = rec["y"]
                lms[i, :n, 2] = rec["z"]
            for i in range(min(k, int(res.face_blendshapes_count))):
                cc = res.face_blendshapes[i]
                nc = int(cc.categories_count)
                idx = _c_records(cc.categories, nc, self._index_dtype)["index"]
                score = _c_records(cc.categories, nc, self._score_dtype)["score"]
                ok = (idx >= 0) & (idx < N_BLENDSHAPES)
                bs[i, idx[ok]] = score[ok]
            for i in range(min(k, int(res.facial_transformation_matrixes_count))):
                m = res.facial_transformation_matrixes[i]
                if m.rows == 4 and m.cols == 4:
                    # column-major storage
                    flat = _c_records(m.data, 16, np.dtype("<f4"))
                    tr[i] = flat.reshape(4, 4).T
            return Detections(lms, bs, tr)
        finally:
            lib.MpFaceLandmarkerCloseResult(ctypes.byref(res))

    def close(self) -> None:
        """Release the tracker."""
        if self._lm is not None:
            self._lm.close()
            self._lm = None
            self._fast = None

    def __enter__(self) -> "VideoLandmarker":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
