"""Decoding video frames onto the constant-rate timeline, streamed or by random access.

Frames come out as C-contiguous ``uint8`` arrays of shape ``(height, width, 3)`` in RGB.
PyAV's ``VideoFrame.to_ndarray()`` returns a *strided view* when FFmpeg pads the rows
(widths that are not a multiple of 32, such as 360 px); such an array looks right to
NumPy but breaks consumers that assume packed rows (MediaPipe reports "no face" on every
frame). :func:`frame_to_rgb` always returns packed rows.

The display matrix is honoured: a clip recorded with a rotation flag comes out upright
(``rotate=False`` gives the coded orientation instead).
"""

from __future__ import annotations

import os
import threading
from collections import OrderedDict
from collections.abc import Iterator
from fractions import Fraction

import av
import numpy as np

from vdub_studio.core.errors import MediaError
from vdub_studio.core.progress import Progress, null_progress
from vdub_studio.media._container import open_input, set_threads, video_stream
from vdub_studio.media.probe import MediaInfo, VideoIndex, probe, video_index
from vdub_studio.media.timeline import map_times, timeline_length

#: Decode forward rather than seek when the wanted frame is at most this many frames ahead.
FORWARD_LIMIT = 24


def frame_to_rgb(frame: av.VideoFrame, rotation: int = 0) -> np.ndarray:
    """A decoded frame as a packed (C-contiguous) RGB ``uint8`` array, rotated for display.

    Parameters
    ----------
    frame : av.VideoFrame
        Any pixel format.
    rotation : int
        Counter-clockwise rotation in degrees (multiple of 90) to apply.

    Returns
    -------
    ndarray of uint8, shape (height, width, 3)
        A new array that owns its rows (never a padded view).
    """
    if frame.format.components[0].bits > 8:
        # high bit depth (ProRes, 10-bit H.264/HEVC): swscale's direct path to rgb24 is
        # biased by about -2 levels; going through rgb48 and rounding is not
        wide = frame.to_ndarray(format="rgb48le").astype(np.uint32)
        arr = ((wide * 255 + 32767) // 65535).astype(np.uint8)
    else:
        arr = frame.to_ndarray(format="rgb24")
    if rotation % 360:
        arr = np.rot90(arr, k=(rotation // 90) % 4)
    return np.ascontiguousarray(arr) if not arr.flags.c_contiguous else arr


class _SourceDecoder:
    """Decodes source frames of one file by index, seeking only when it pays."""

    def __init__(self, path: str | os.PathLike, index: VideoIndex, threads: int | None) -> None:
        self._path = path
        self._index = index
        self._container = open_input(path)
        self._stream = video_stream(self._container, path)
        self._threads = threads
        set_threads(self._stream, threads)
        self._keys = np.flatnonzero(index.keyframe)  # keyframe indices, sorted
        self._frames: Iterator[av.VideoFrame] | None = None
        self._last = -1  # index of the last frame returned by the current pass, -1 before any

    def close(self) -> None:
        self._frames = None
        self._container.close()

    def _key_at_or_before(self, k: int) -> int:
        i = int(np.searchsorted(self._keys, k, side="right")) - 1
        return int(self._keys[i]) if i >= 0 else 0

    def _restart(self, k: int) -> int:
        """Position the demuxer at the keyframe at or before source frame ``k``; return its index."""
        j = self._key_at_or_before(k)
        if j == 0:
            # The very start: reopen rather than seek. Seeking to 0 in an MPEG program
            # stream lands on the *second* keyframe, which repeated it for frames 0-11.
            self._frames = None
            self._container.close()
            self._container = open_input(self._path)
            self._stream = video_stream(self._container, self._path)
            set_threads(self._stream, self._threads)
        else:
            self._container.seek(int(self._index.pts[j]), stream=self._stream, backward=True, any_frame=False)
        self._frames = self._decode_all()
        self._last = -1
        return j

    def _decode_all(self) -> Iterator[av.VideoFrame]:
        try:
            yield from self._container.decode(self._stream)
        except av.FFmpegError as exc:
            raise MediaError(f"Cannot decode the video of {self._path}: {exc.strerror or exc}.") from None

    def _index_of(self, frame: av.VideoFrame) -> int:
        ts = frame.pts if frame.pts is not None else frame.best_effort_timestamp
        if ts is None:
            return self._last + 1
        pts = self._index.pts
        k = int(np.searchsorted(pts, ts))
        if k >= pts.size:
            return pts.size - 1
        if k > 0 and pts[k] != ts and ts - pts[k - 1] < pts[k] - ts:
            k -= 1
        return k

    def _advance(self) -> tuple[int, av.VideoFrame] | None:
        assert self._frames is not None
        for frame in self._frames:
            k = self._index_of(frame)
            if self._last >= 0 and k <= self._last:
                k = min(self._last + 1, self._index.pts.size - 1)  # repeated timestamps: count on
            self._last = k
            return k, frame
        return None

    def get(self, k: int) -> av.VideoFrame:
        """Source frame ``k`` (or, if the decoder never outputs it, the next one it does)."""
        n = self._index.pts.size
        if not 0 <= k < n:
            raise IndexError(f"source frame {k} out of range 0..{n - 1}")
        key_before = self._key_at_or_before(k)
        if self._frames is None or k <= self._last or (key_before > self._last + 1 and k - self._last > FORWARD_LIMIT):
            return self._seek_and_get(k)
        while (got := self._advance()) is not None:
            if got[0] >= k:
                return got[1]
        raise MediaError(f"Cannot decode frame {k} of {self._path}: the stream ends early.")

    def _seek_and_get(self, k: int) -> av.VideoFrame:
        attempt = k
        while True:
            j = self._restart(attempt)
            first = True
            while (got := self._advance()) is not None:
                idx, frame = got
                if first and idx > k and j > 0:
                    break  # the seek landed after the frame: step back one keyframe
                first = False
                if idx >= k:
                    return frame
            else:
                if j == 0:
                    raise MediaError(f"Cannot decode frame {k} of {self._path}: the stream ends early.")
            attempt = j - 1


class VideoReader:
    """Random access to the frames of a video on its constant-rate timeline.

    Sequential reads decode forward without seeking; a jump seeks to the nearest keyframe
    before the wanted frame. The last ``cache_size`` decoded frames are kept, so stepping
    back and forth around the playhead is cheap. Calls from several threads are
    serialised (one decoder per reader).

    Parameters
    ----------
    path : path-like
        A video file.
    fps : Fraction or int, optional
        Timeline rate; defaults to the clip's own (:attr:`MediaInfo.fps`).
    cache_size : int
        Number of decoded frames kept.
    rotate : bool
        Apply the display matrix rotation.
    threads : int, optional
        Decoder threads (``0`` = one per core).

    Attributes
    ----------
    info : MediaInfo
        What :func:`probe` found.
    fps : Fraction
        Timeline rate.
    mapping : ndarray of int64
        Source frame index for every timeline frame (see
        :func:`~vdub_studio.media.timeline_mapping`).

    Examples
    --------
    >>> with VideoReader("clip.mp4") as reader:          # doctest: +SKIP
    ...     rgb = reader.frame(10)                        # (H, W, 3) uint8, read-only
    """

    def __init__(
        self,
        path: str | os.PathLike,
        *,
        fps: Fraction | int | None = None,
        cache_size: int = 16,
        rotate: bool = True,
        threads: int | None = None,
    ) -> None:
        if cache_size < 1:
            raise ValueError(f"cache_size must be >= 1, got {cache_size}")
        self.info: MediaInfo = probe(path)
        self.fps = self.info.fps if fps is None else Fraction(fps)
        if self.fps <= 0:
            raise ValueError(f"fps must be positive, got {fps}")
        self._index = video_index(path)
        self.mapping = map_times(self._index.times(), self.fps, timeline_length(self.info.duration, self.fps))
        self.mapping.setflags(write=False)
        self._rotation = self.info.rotation if rotate else 0
        self._cache: OrderedDict[int, np.ndarray] = OrderedDict()
        self._cache_size = cache_size
        self._decoder: _SourceDecoder | None = _SourceDecoder(path, self._index, threads)
        self._lock = threading.Lock()

    @property
    def n_frames(self) -> int:
        """Number of timeline frames."""
        return int(self.mapping.size)

    def __len__(self) -> int:
        return self.n_frames

    @property
    def shape(self) -> tuple[int, int, int]:
        """``(height, width, 3)`` of the returned frames."""
        w, h = self.info.display_size if self._rotation else (self.info.width, self.info.height)
        return h, w, 3

    def frame(self, t: int) -> np.ndarray:
        """Timeline frame ``t`` as a read-only C-contiguous RGB ``uint8`` array.

        Raises
        ------
        IndexError
            If ``t`` is outside ``0..n_frames-1``.
        """
        t = int(t)
        if not 0 <= t < self.n_frames:
            raise IndexError(f"frame {t} out of range 0..{self.n_frames - 1}")
        return self.source_frame(int(self.mapping[t]))

    def source_frame(self, k: int) -> np.ndarray:
        """Source frame ``k`` (presentation order), read-only."""
        k = int(k)
        with self._lock:
            if self._decoder is None:
                raise ValueError("VideoReader is closed")
            cached = self._cache.get(k)
            if cached is not None:
                self._cache.move_to_end(k)
                return cached
            rgb = frame_to_rgb(self._decoder.get(k), self._rotation)
            rgb.setflags(write=False)
            self._cache[k] = rgb
            while len(self._cache) > self._cache_size:
                self._cache.popitem(last=False)
            return rgb

    def __iter__(self) -> Iterator[np.ndarray]:
        for t in range(self.n_frames):
            yield self.frame(t)

    def close(self) -> None:
        """Release the file and the cache (idempotent)."""
        with self._lock:
            if self._decoder is not None:
                self._decoder.close()
                self._decoder = None
            self._cache.clear()

    def __enter__(self) -> "VideoReader":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _timeline_span(path, fps, start: int, stop: int | None):
    """The probe, frame index, timeline-to-source mapping and checked ``stop`` of a decode of ``start:stop``."""
    info = probe(path)
    rate = info.fps if fps is None else Fraction(fps)
    if rate <= 0:
        raise ValueError(f"fps must be positive, got {fps}")
    index = video_index(path)
    mapping = map_times(index.times(), rate, timeline_length(info.duration, rate))
    stop = mapping.size if stop is None else min(int(stop), mapping.size)
    if not 0 <= start <= stop:
        raise ValueError(f"start must be in 0..{stop}, got {start}")
    return info, index, mapping, stop


def iter_frames(
    path: str | os.PathLike,
    *,
    start: int = 0,
    stop: int | None = None,
    fps: Fraction | int | None = None,
    progress: Progress | None = None,
    rotate: bool = True,
    threads: int | None = None,
) -> Iterator[tuple[int, np.ndarray]]:
    """Stream the frames of a video on its constant-rate timeline.

    Parameters
    ----------
    path : path-like
        A video file.
    start, stop : int
        Timeline range ``[start, stop)``; ``stop=None`` runs to the end.
    fps : Fraction or int, optional
        Timeline rate; defaults to the clip's own. A variable-rate clip is mapped
        onto it by :func:`~vdub_studio.media.timeline_mapping` (frames duplicated or
        dropped, nearest earlier by timestamp).
    progress : Progress, optional
        Updated once per frame; cancelling raises :class:`Cancelled`.
    rotate : bool
        Apply the display matrix rotation.
    threads : int, optional
        Decoder threads (``0`` = one per core).

    Yields
    ------
    t : int
        Timeline frame index.
    rgb : ndarray of uint8, shape (height, width, 3)
        C-contiguous RGB; a fresh, writable array per yielded frame. Only one decoded
        frame is held at a time.

    Raises
    ------
    MediaError
        If the file is missing, not media, has no video stream or fails to decode.
    """
    progress = progress or null_progress()
    info, index, mapping, stop = _timeline_span(path, fps, start, stop)
    rotation = info.rotation if rotate else 0
    decoder = _SourceDecoder(path, index, threads)
    try:
        held_k, held = -1, None  # a pristine copy of a frame that the timeline shows again
        for t in range(start, stop):
            progress.update(t - start, stop - start)
            k = int(mapping[t])
            rgb = held if k == held_k and held is not None else frame_to_rgb(decoder.get(k), rotation)
            if t + 1 < stop and int(mapping[t + 1]) == k:
                held_k, held = k, rgb
                yield t, rgb.copy()
            else:
                held_k, held = -1, None
                yield t, rgb
        progress.update(1.0)
    finally:
        decoder.close()


def iter_video_frames(
    path: str | os.PathLike,
    *,
    start: int = 0,
    stop: int | None = None,
    fps: Fraction | int | None = None,
    threads: int | None = None,
) -> Iterator[tuple[int, av.VideoFrame]]:
    """Stream the decoded frames of a video on its timeline, in the decoder's own pixel format.

    As :func:`iter_frames`, without the conversion to RGB (and without the
    display rotation: callers that need it use :func:`iter_frames`). An export
    that changes only part of each frame edits these in place
    (:mod:`vdub_studio.media.planes`) and hands them to the encoder, so the
    untouched pixels keep the decoder's samples and bit depth.

    Yields
    ------
    t : int
        Timeline frame index.
    frame : av.VideoFrame
        A frame the timeline shows twice is yielded as two copies, so editing
        one (:func:`~vdub_studio.media.planes.write_box`) leaves the other as decoded.

    Raises
    ------
    MediaError
        If the file is missing, not media, has no video stream or fails to decode.
    """
    from vdub_studio.media.planes import copy_frame

    info, index, mapping, stop = _timeline_span(path, fps, start, stop)
    decoder = _SourceDecoder(path, index, threads)
    try:
        held_k, held = -1, None
        for t in range(start, stop):
            k = int(mapping[t])
            frame = held if k == held_k and held is not None else decoder.get(k)
            if t + 1 < stop and int(mapping[t + 1]) == k:
                held_k, held = k, frame
                yield t, copy_frame(frame)
            else:
                held_k, held = -1, None
                yield t, frame
    finally:
        decoder.close()
