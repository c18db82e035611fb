"""What a media file holds: :func:`probe` and the frame index the decoder seeks with.

The frame count, the frame rate and the variable-frame-rate verdict come from the
timestamps of *every* video packet, read by demuxing alone (no decoding). Demuxing a
shot is cheap (milliseconds for a minute of video) and it is the only way to get an
exact frame count: containers such as MPEG-PS do not store one, and a sample of the
first seconds misses frame-rate changes later in a clip. Only the first frame is
decoded, to read its rotation (display matrix).
"""

from __future__ import annotations

import functools
import os
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path

import av
import numpy as np

from vdub_studio.core.errors import MediaError
from vdub_studio.core.timebase import Timebase
from vdub_studio.media._container import check_input, open_input, video_stream

#: Rates a measured frame rate is snapped to when it lies within :data:`SNAP_TOLERANCE`.
STANDARD_RATES: tuple[Fraction, ...] = tuple(
    Fraction(r)
    for r in (
        Fraction(24000, 1001), 24, 25, Fraction(30000, 1001), 30, 48, 50,
        Fraction(60000, 1001), 60, 90, 100, Fraction(120000, 1001), 120, 240,
        10, 12, Fraction(25, 2), 15, 20,
    )
)
#: Relative distance within which a measured rate is replaced by a standard one.
SNAP_TOLERANCE = 0.005
#: A frame interval further than this from the median (relative, and at least two
#: time-base ticks, which absorbs the rounding of millisecond time bases) makes a clip VFR.
VFR_TOLERANCE = 0.05


@dataclass(frozen=True)
class AudioStreamInfo:
    """One audio stream of a media file.

    Attributes
    ----------
    index : int
        Position among the file's audio streams; the ``stream`` argument of
        :func:`~vdub_studio.media.read_audio`.
    stream_index : int
        Index of the stream in the container (FFmpeg's numbering).
    codec : str
        Decoder name, for example ``"aac"``.
    sample_rate : int
        Samples per second.
    channels : int
        Number of channels.
    duration : float or None
        Length in seconds, when the container states it.
    start_time : float
        Time of the first sample on the container clock, in seconds.
    """

    index: int
    stream_index: int
    codec: str
    sample_rate: int
    channels: int
    duration: float | None
    start_time: float


@dataclass(frozen=True)
class ColourTags:
    """How a video's samples are to be read as colour: FFmpeg's enumerations (``AVColorPrimaries`` ...).

    Attributes
    ----------
    primaries, transfer, matrix : int
        1 = BT.709, 2 = unspecified (the default), 9 = BT.2020 ...; ``matrix`` is
        FFmpeg's ``colorspace`` (AVColorSpace).
    range : int
        0 = unspecified, 1 = limited ("MPEG"), 2 = full ("JPEG").

    Examples
    --------
    >>> ColourTags().unspecified
    True
    """

    primaries: int = 2
    transfer: int = 2
    matrix: int = 2
    range: int = 0

    @property
    def unspecified(self) -> bool:
        """Whether the source states nothing about its colour."""
        return self == ColourTags()


@dataclass(frozen=True)
class MediaInfo:
    """What :func:`probe` found in a media file.

    Attributes
    ----------
    path : Path
        The file.
    container : str
        FFmpeg's name of the container format.
    codec : str
        Video decoder name.
    pix_fmt : str
        Pixel format of the decoded frames, for example ``"yuv420p"``.
    width, height : int
        Size of the coded frames in pixels (before rotation).
    rotation : int
        Counter-clockwise rotation in degrees (0, 90, 180 or 270) that the display
        matrix asks for; the decoder applies it (see :attr:`display_size`).
    fps : Fraction
        Rate of the constant-rate timeline the clip is decoded onto. For a constant
        frame rate it is the stream's exact rate; for a variable one, the rate of the
        typical frame interval (the mean of those near the median), snapped to a
        standard rate when within 2 %.
    average_rate : Fraction
        Source frames per second over the whole clip.
    is_vfr : bool
        True when the frame intervals vary (see :data:`VFR_TOLERANCE`).
    n_frames : int
        Number of source frames (video packets with a timestamp).
    duration : float
        Length of the video in seconds: from the first frame's timestamp to the end of
        the last frame.
    start_time : float
        Timestamp of the first video frame on the container clock, in seconds.
    audio : tuple of AudioStreamInfo
        The audio streams, in file order.
    declared_frames : int
        Frames the container's header announces (0 when it says nothing). More than
        the file holds means the file was cut short (see :meth:`check_complete`).
    colour : ColourTags
        Colour primaries, transfer, matrix and range of the decoded frames, as
        tagged (unspecified stays unspecified: an export copies them, never guesses).
    """

    path: Path
    container: str
    codec: str
    pix_fmt: str
    width: int
    height: int
    rotation: int
    fps: Fraction
    average_rate: Fraction
    is_vfr: bool
    n_frames: int
    duration: float
    start_time: float
    audio: tuple[AudioStreamInfo, ...] = field(default_factory=tuple)
    declared_frames: int = 0
    colour: ColourTags = field(default_factory=lambda: ColourTags())

    @property
    def ends_early(self) -> bool:
        """Whether the header announces more frames than the file holds (a truncated copy)."""
        return self.declared_frames > self.n_frames + 1

    def check_complete(self) -> None:
        """Raise :class:`MediaError` if the file ends before its announced length."""
        if self.ends_early:
            raise MediaError(f"{self.path} ends early: it holds {self.n_frames} of the {self.declared_frames} frames "
                             "its header announces (an interrupted copy or download?); use a complete file")

    @property
    def frame_count(self) -> int:
        """Alias of :attr:`n_frames`."""
        return self.n_frames

    @property
    def timeline_frames(self) -> int:
        """Number of frames of the constant-rate timeline: ``round(duration * fps)``."""
        return max(1, round(Fraction(self.duration) * self.fps)) if self.n_frames else 0

    @property
    def timebase(self) -> Timebase:
        """The constant-rate timeline as a :class:`~vdub_studio.core.timebase.Timebase`."""
        return Timebase(self.fps, self.timeline_frames)

    @property
    def display_size(self) -> tuple[int, int]:
        """``(width, height)`` of the decoded frames after rotation."""
        return (self.height, self.width) if self.rotation in (90, 270) else (self.width, self.height)

    @property
    def has_audio(self) -> bool:
        """Whether the file holds at least one audio stream."""
        return bool(self.audio)


@dataclass(frozen=True)
class VideoIndex:
    """Timestamps of every source frame, in presentation order (internal to the decoder).

    Attributes
    ----------
    time_base : Fraction
        Seconds per timestamp tick.
    pts : ndarray of int64
        Sorted, unique presentation timestamps.
    keyframe : ndarray of bool
        Whether each frame is a keyframe (a place a seek can land).
    end_pts : int
        Timestamp of the end of the last frame.
    """

    time_base: Fraction
    pts: np.ndarray
    keyframe: np.ndarray
    end_pts: int

    def times(self) -> np.ndarray:
        """Start of every source frame in seconds, relative to the first frame."""
        return (self.pts - self.pts[0]).astype(np.float64) * float(self.time_base)


def probe(path: str | os.PathLike) -> MediaInfo:
    """Describe the video and audio streams of a media file.

    Parameters
    ----------
    path : path-like
        A video file (any container FFmpeg reads).

    Returns
    -------
    MediaInfo
        Size, rotation, exact frame rate, frame count, VFR verdict and audio streams.

    Raises
    ------
    MediaError
        If the file is missing, is not media, or has no video stream.

    Examples
    --------
    >>> probe("missing.mp4")
    Traceback (most recent call last):
    ...
    vdub_studio.core.errors.MediaError: Media file not found: missing.mp4.
    """
    return _probe_cached(*_file_key(path))[0]


def video_index(path: str | os.PathLike) -> VideoIndex:
    """The frame timestamps of ``path`` (cached with :func:`probe`)."""
    return _probe_cached(*_file_key(path))[1]


def clear_probe_cache() -> None:
    """Forget every probed file (results are otherwise cached by path, size and mtime)."""
    _probe_cached.cache_clear()


def _file_key(path: str | os.PathLike) -> tuple[str, int, int]:
    p = check_input(path)  # missing, a folder, a pipe or a device: one sentence before FFmpeg sees it
    st = p.stat()
    return str(p), st.st_size, st.st_mtime_ns


@functools.lru_cache(maxsize=64)
def _probe_cached(path: str, size: int, mtime_ns: int) -> tuple[MediaInfo, VideoIndex]:
    p = Path(path)
    with open_input(p) as container:
        vs = video_stream(container, p)
        audio = tuple(_audio_info(i, a) for i, a in enumerate(container.streams.audio))
        index = _scan_packets(container, vs)
        if index is None:
            container.seek(0)
            index = _scan_frames(container, vs, p)
        codec, pix_fmt = vs.codec_context.name, (vs.format.name if vs.format else "")
        width, height = vs.width, vs.height
        declared = int(vs.frames or 0)
        stream_rates = [r for r in (vs.average_rate, vs.guessed_rate) if r]
        container_name = container.format.name
    rotation, first_fmt, colour = _first_frame_facts(p)
    pix_fmt = first_fmt or pix_fmt
    fps, average, vfr = _rates(index, stream_rates)
    tb = index.time_base
    info = MediaInfo(
        path=p,
        container=container_name,
        codec=codec,
        pix_fmt=pix_fmt,
        width=width,
        height=height,
        rotation=rotation,
        fps=fps,
        average_rate=average,
        is_vfr=vfr,
        n_frames=len(index.pts),
        duration=float((index.end_pts - index.pts[0]) * tb),
        start_time=float(index.pts[0] * tb),
        audio=audio,
        declared_frames=declared,
        colour=colour,
    )
    return info, index


def _audio_info(i: int, a: av.audio.stream.AudioStream) -> AudioStreamInfo:
    tb = a.time_base or Fraction(1, a.rate or 1)
    return AudioStreamInfo(
        index=i,
        stream_index=a.index,
        codec=a.codec_context.name,
        sample_rate=int(a.rate or 0),
        channels=int(a.channels or 0),
        duration=float(a.duration * tb) if a.duration else None,
        start_time=float(a.start_time * tb) if a.start_time is not None else 0.0,
    )


def _finish_index(tb: Fraction, pts: list[int], key: list[bool], durations: list[int]) -> VideoIndex:
    order = np.argsort(np.asarray(pts, dtype=np.int64), kind="stable")
    pts_a = np.asarray(pts, dtype=np.int64)[order]
    key_a = np.asarray(key, dtype=bool)[order]
    dur_a = np.asarray(durations, dtype=np.int64)[order]
    uniq = np.concatenate([[True], np.diff(pts_a) > 0])
    pts_a, key_a, dur_a = pts_a[uniq], key_a[uniq], dur_a[uniq]
    key_a[0] = True  # a decoder always starts somewhere: the first frame is where seeking to 0 lands
    deltas = np.diff(pts_a)
    # the last frame lasts as its container says, else as long as the one before it
    last = int(dur_a[-1]) if dur_a[-1] > 0 else (int(deltas[-1]) if len(deltas) else 0)
    if last <= 0:
        last = max(1, round(1 / (25 * tb)))
    for arr in (pts_a, key_a):
        arr.setflags(write=False)
    return VideoIndex(time_base=tb, pts=pts_a, keyframe=key_a, end_pts=int(pts_a[-1]) + last)


def _scan_packets(container, vs) -> VideoIndex | None:
    """Index by demuxing; ``None`` when too many packets lack a timestamp."""
    pts, key, durations, missing = [], [], [], 0
    for packet in container.demux(vs):
        if packet.size == 0 or packet.is_discard:
            continue  # the flush packet at the end; frames an edit list cuts (decoded, never shown)
        if packet.pts is None:
            missing += 1
            continue
        pts.append(int(packet.pts))
        key.append(bool(packet.is_keyframe))
        durations.append(int(packet.duration or 0))
    if not pts or missing > 0.05 * (len(pts) + missing):
        return None
    return _finish_index(vs.time_base, pts, key, durations)


def _scan_frames(container, vs, path: Path) -> VideoIndex:
    """Index by decoding, for streams whose packets carry no timestamps (raw elementary streams)."""
    pts, key, durations = [], [], []
    rate = vs.average_rate or vs.guessed_rate or Fraction(25)
    tb = vs.time_base or 1 / rate
    step = max(1, round(1 / (rate * tb)))
    try:
        for i, frame in enumerate(container.decode(vs)):
            ts = frame.pts if frame.pts is not None else frame.best_effort_timestamp
            pts.append(int(ts) if ts is not None else i * step)
            key.append(bool(frame.key_frame))
            durations.append(int(frame.duration or 0))
    except av.FFmpegError as exc:
        raise MediaError(f"Cannot decode the video of {path}: {exc.strerror or exc}.") from None
    if not pts:
        raise MediaError(f"{path} has a video stream but no decodable frame.")
    return _finish_index(tb, pts, key, durations)


def _first_frame_facts(path: Path) -> tuple[int, str, ColourTags]:
    """Rotation (display matrix, counter-clockwise degrees), pixel format and colour tags of the first frame."""
    with open_input(path) as container:
        vs = video_stream(container, path)
        try:
            for frame in container.decode(vs):
                rot = int(round(float(frame.rotation or 0) / 90.0)) * 90 % 360
                colour = ColourTags(int(frame.color_primaries), int(frame.color_trc), int(frame.colorspace),
                                    int(frame.color_range))
                return rot, frame.format.name, colour
        except av.FFmpegError as exc:
            raise MediaError(f"Cannot decode the video of {path}: {exc.strerror or exc}.") from None
    raise MediaError(f"{path} has a video stream but no decodable frame.")


def snap_rate(rate: Fraction, tolerance: float = SNAP_TOLERANCE) -> Fraction:
    """``rate`` replaced by the nearest standard rate within ``tolerance`` (relative).

    Examples
    --------
    >>> snap_rate(Fraction(2997, 100))
    Fraction(30000, 1001)
    >>> snap_rate(Fraction(31, 2))
    Fraction(31, 2)
    """
    best = min(STANDARD_RATES, key=lambda r: abs(r - rate))
    if abs(best - rate) <= tolerance * best:
        return best
    return rate if rate.denominator <= 1001 else rate.limit_denominator(1001)


def _rates(index: VideoIndex, stream_rates: list[Fraction]) -> tuple[Fraction, Fraction, bool]:
    """``(timeline fps, average rate, is_vfr)`` from the frame timestamps."""
    tb = index.time_base
    n = len(index.pts)
    if n < 2:
        rate = Fraction(stream_rates[0]) if stream_rates else Fraction(25)
        return rate, rate, False
    deltas = np.diff(index.pts)
    median = float(np.median(deltas))
    tol = max(2.0, VFR_TOLERANCE * median)
    vfr = bool(np.any(np.abs(deltas - median) > tol))
    span = int(index.pts[-1] - index.pts[0])
    average = Fraction(n - 1) / (span * tb)
    if vfr:
        # the rate the clip mostly runs at: mean of the intervals near the median one
        # (a mean, because a millisecond time base rounds 33.3 ms to 33 or 34)
        typical = float(np.mean(deltas[np.abs(deltas - median) <= tol]))
        fps = snap_rate(1 / (Fraction(typical).limit_denominator(100000) * tb), tolerance=0.02)
    else:
        candidates = [Fraction(r) for r in stream_rates] + list(STANDARD_RATES)
        best = min(candidates, key=lambda r: abs(r - average))
        fps = best if abs(best - average) <= SNAP_TOLERANCE * best else snap_rate(average)
    average = next((Fraction(r) for r in stream_rates if abs(r - average) <= 1e-3 * average), average)
    return fps, average if average.denominator <= 100000 else average.limit_denominator(100000), vfr
