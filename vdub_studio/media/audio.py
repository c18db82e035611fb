"""Reading audio tracks (of videos or of plain audio files), resampled with PyAV.

Samples are ``float32`` in ``[-1, 1]``. By default the audio of a video is aligned to
its first video frame (sample 0 is shown with frame 0), whatever the two streams' start
times in the container; plain audio files start at their first sample. AAC tracks may end
with up to 1024 samples of encoder padding that decoders do not trim.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import av
import numpy as np

from vdub_studio.core.errors import MediaError
from vdub_studio.media._container import open_input
from vdub_studio.media.probe import probe

_LAYOUTS = {1: "mono", 2: "stereo"}


@dataclass(frozen=True, eq=False)
class AudioSource:
    """Where the audio of an output comes from: a track of a file, or samples in memory.

    Build one with :meth:`from_file` or :meth:`from_samples`; functions that take an
    audio source also accept a path, a ``(path, stream)`` pair or a ``(samples, rate)``
    pair (see :func:`as_audio_source`).

    Attributes
    ----------
    path : Path or None
        File holding the audio (a video or a plain audio file).
    stream : int or None
        Position among the file's audio streams (``None`` = the first).
    samples : ndarray of float32, shape (n,) or (n, channels), or None
        Samples in ``[-1, 1]``.
    rate : int or None
        Sample rate of ``samples``.
    align : bool
        For a file: start at its first video frame (see :func:`read_audio`).
    skip_s : float
        For a file: seconds of it (after the alignment) that are dropped before
        the first sample streamed; negative: that much silence comes first.
        Counted in whole samples, so the samples themselves are untouched.
    """

    path: Path | None = None
    stream: int | None = None
    samples: np.ndarray | None = None
    rate: int | None = None
    align: bool = True
    skip_s: float = 0.0

    @classmethod
    def from_file(cls, path: str | os.PathLike, stream: int | None = None, *, align: bool = True,
                  skip_s: float = 0.0) -> "AudioSource":
        """The audio track ``stream`` (default: the first) of ``path``.

        With ``align`` the audio starts at the file's first video frame, as in
        :func:`read_audio`; ``skip_s`` then drops (or, negative, prepends as
        silence) that many seconds.
        """
        return cls(path=Path(path), stream=stream, align=align, skip_s=float(skip_s))

    @classmethod
    def from_samples(cls, samples: np.ndarray, rate: int) -> "AudioSource":
        """Samples in memory (copied, so later changes to ``samples`` do not leak in)."""
        arr = np.array(samples, dtype=np.float32, copy=True)
        if arr.ndim not in (1, 2) or arr.size == 0 or (arr.ndim == 2 and arr.shape[1] < 1):
            raise ValueError(f"samples must be a non-empty (n,) or (n, channels) array, got shape {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise ValueError("samples must be finite")
        if int(rate) <= 0:
            raise ValueError(f"rate must be positive, got {rate}")
        arr = arr.reshape(arr.shape[0], -1)
        arr.setflags(write=False)
        return cls(samples=arr, rate=int(rate))

    @property
    def channels(self) -> int:
        """Channel count of the source."""
        if self.samples is not None:
            return int(self.samples.shape[1])
        with open_input(self.path) as container:
            return int(_pick_stream(container, self.path, self.stream).channels or 1)

    @property
    def layout(self) -> str | None:
        """FFmpeg's name of the source's channel layout ("mono", "stereo", "5.1", ...), None if unnamed."""
        if self.samples is not None:
            return _LAYOUTS.get(int(self.samples.shape[1]))
        with open_input(self.path) as container:
            st = _pick_stream(container, self.path, self.stream)
            lay = st.layout
            return lay.name if lay is not None and lay.nb_channels == (st.channels or 1) else None

    @property
    def sample_format(self) -> str:
        """FFmpeg's name of the source's sample format, ``"s24"`` for 24-bit PCM (``"flt"`` in memory)."""
        if self.samples is not None:
            return "flt"
        with open_input(self.path) as container:
            st = _pick_stream(container, self.path, self.stream)
            name = st.format.name.rstrip("p") if st.format is not None else "flt"
            codec = st.codec_context.name or ""
            return "s24" if name == "s32" and "24" in codec else name

    @property
    def sample_rate(self) -> int:
        """Sample rate of the source."""
        if self.samples is not None:
            return int(self.rate)
        with open_input(self.path) as container:
            return int(_pick_stream(container, self.path, self.stream).rate)

    def check(self) -> "AudioSource":
        """Raise :class:`MediaError` now if the source cannot be read; return itself."""
        if self.samples is None:
            with open_input(self.path) as container:
                _pick_stream(container, self.path, self.stream)
        return self

    def chunks(self, *, rate: int | None = None, channels: int | None = None) -> Iterator[np.ndarray]:
        """Stream the audio as ``float32`` chunks of shape ``(n, channels)``.

        Samples in memory are converted with :func:`resample_samples`; file tracks are
        decoded and resampled with PyAV's ``AudioResampler`` as they stream.
        """
        if self.samples is not None:
            yield resample_samples(self.samples, self.rate, rate or self.rate, channels or self.channels)
        else:
            start = video_start(self.path) if self.align else None
            yield from iter_audio(self.path, rate=rate, channels=channels, stream=self.stream, start=start,
                                  skip_s=self.skip_s)


AudioLike = AudioSource | str | os.PathLike | tuple


def as_audio_source(audio: AudioLike) -> AudioSource:
    """Turn a path, a ``(path, stream)`` or a ``(samples, rate)`` pair into an :class:`AudioSource`.

    Examples
    --------
    >>> as_audio_source((np.zeros(160), 16000)).rate
    16000
    >>> as_audio_source("dub.wav").path.name
    'dub.wav'
    """
    if isinstance(audio, AudioSource):
        return audio
    if isinstance(audio, (str, os.PathLike)):
        return AudioSource.from_file(audio)
    if isinstance(audio, tuple) and len(audio) == 2:
        first, second = audio
        if isinstance(first, (str, os.PathLike)):
            return AudioSource.from_file(first, None if second is None else int(second))
        if isinstance(first, np.ndarray):
            return AudioSource.from_samples(first, int(second))
    raise TypeError(
        "audio must be an AudioSource, a path, a (path, stream index) pair or a (samples, rate) pair, "
        f"got {type(audio).__name__}"
    )


def resample_samples(samples: np.ndarray, rate: int, out_rate: int, channels: int) -> np.ndarray:
    """Samples ``(n, ch)`` at ``rate`` converted to ``channels`` channels at ``out_rate``.

    Channels are averaged down to mono, a mono track is copied to every channel, other
    counts keep the first channels (or repeat the last). The rate is changed by PyAV's
    ``AudioResampler`` (FFmpeg's swresample).
    """
    arr = np.asarray(samples, dtype=np.float32).reshape(len(samples), -1)
    if arr.shape[1] != channels:
        if channels == 1:
            arr = arr.mean(axis=1, keepdims=True)
        elif arr.shape[1] == 1:
            arr = np.repeat(arr, channels, axis=1)
        else:
            idx = np.minimum(np.arange(channels), arr.shape[1] - 1)
            arr = arr[:, idx]
    if rate == out_rate or arr.shape[0] == 0:
        return np.ascontiguousarray(arr, dtype=np.float32)
    layout = _LAYOUTS.get(channels)
    if layout is None:
        # swresample needs a named layout: resample each channel alone
        return np.stack([resample_samples(arr[:, c], rate, out_rate, 1)[:, 0] for c in range(channels)], axis=1)
    frame = av.AudioFrame.from_ndarray(np.ascontiguousarray(arr.reshape(1, -1)), format="flt", layout=layout)
    frame.sample_rate = int(rate)
    resampler = av.AudioResampler(format="flt", layout=layout, rate=int(out_rate))
    out = [f.to_ndarray().reshape(-1, channels) for f in [*resampler.resample(frame), *resampler.resample(None)]]
    return np.concatenate(out) if out else np.zeros((0, channels), np.float32)


def video_start(path: str | os.PathLike) -> float | None:
    """Time of the first video frame of ``path`` on its clock, or ``None`` if it has no video."""
    try:
        return probe(path).start_time
    except MediaError as exc:
        if "no video stream" in str(exc):
            return None
        raise


def _pick_stream(container, path, stream: int | None) -> av.audio.stream.AudioStream:
    streams = container.streams.audio
    if not streams:
        raise MediaError(f"{Path(path)} has no audio track.")
    i = 0 if stream is None else int(stream)
    if not 0 <= i < len(streams):
        raise MediaError(f"{Path(path)} has no audio track {i} (it has {len(streams)}).")
    return streams[i]


def iter_audio(
    path: str | os.PathLike,
    *,
    rate: int | None = None,
    channels: int | None = None,
    stream: int | None = None,
    start: float | None = None,
    skip_s: float = 0.0,
) -> Iterator[np.ndarray]:
    """Decode an audio track as it streams, in ``float32`` chunks of shape ``(n, channels)``.

    Parameters
    ----------
    path : path-like
        A video or audio file.
    rate : int, optional
        Output sample rate; ``None`` keeps the track's.
    channels : int, optional
        Output channel count (1 = mono downmix); ``None`` keeps the track's.
    stream : int, optional
        Position among the audio streams; ``None`` = the first.
    start : float, optional
        Time on the file's clock (seconds) that the first output sample stands for:
        audio that starts later is preceded by silence, audio before it is dropped.
        ``None``: the first decoded sample comes first.
    skip_s : float
        Seconds dropped after that (negative: silence inserted), in whole samples.

    Raises
    ------
    MediaError
        If the file is missing, not media, or has no such audio track.
    """
    container = open_input(path)
    try:
        st = _pick_stream(container, path, stream)
        n_in = int(st.channels or 1)
        out_ch = n_in if channels is None else int(channels)
        if out_ch < 1:
            raise ValueError(f"channels must be >= 1, got {channels}")
        # resample in the track's own layout, then mix channels by plain averaging
        # (swresample's downmix weights 1/sqrt(2) per channel and would exceed [-1, 1]);
        # surround to stereo uses swresample's standard downmix, which keeps the centre
        if out_ch == 2 and n_in > 2:
            layout, n_res = "stereo", 2
        else:
            layout = st.layout.name if st.layout and st.layout.nb_channels == n_in else _LAYOUTS.get(n_in)
            n_res = n_in
        resampler = av.AudioResampler(format="flt", layout=layout, rate=int(rate) if rate else None)

        def convert(frames: list[av.AudioFrame]) -> Iterator[np.ndarray]:
            for out in frames:
                arr = out.to_ndarray().reshape(-1, n_res)
                yield arr if out_ch == n_res else resample_samples(arr, 1, 1, out_ch)

        out_rate = int(rate) if rate else int(st.rate)
        skip = None  # samples to drop (> 0) or silence to insert (< 0), fixed at the first frame

        def aligned(chunks: Iterator[np.ndarray]) -> Iterator[np.ndarray]:
            nonlocal skip
            for arr in chunks:
                if skip and skip > 0:
                    cut = min(skip, len(arr))
                    arr, skip = arr[cut:], skip - cut
                if len(arr):
                    yield arr

        try:
            for frame in container.decode(st):
                if skip is None:
                    lead = 0.0
                    if start is not None:
                        first = frame.time if frame.time is not None else float(st.start_time or 0) * float(st.time_base)
                        lead = start - first
                    skip = round((lead + float(skip_s)) * out_rate)
                    if skip < 0:
                        yield np.zeros((-skip, out_ch), np.float32)
                yield from aligned(convert(resampler.resample(frame)))
            yield from aligned(convert(resampler.resample(None)))
        except av.FFmpegError as exc:
            raise MediaError(f"Cannot decode the audio of {Path(path)}: {exc.strerror or exc}.") from None
    finally:
        container.close()


def read_audio(
    path: str | os.PathLike,
    *,
    rate: int | None = 16000,
    mono: bool = True,
    stream: int | None = None,
    align: bool = True,
) -> tuple[np.ndarray, int]:
    """Read a whole audio track, resampled.

    Parameters
    ----------
    path : path-like
        A video, or a plain audio file (wav, flac, ...).
    rate : int or None
        Output sample rate; ``None`` keeps the track's own (for export).
        The default, 16 kHz, suits speech analysis.
    mono : bool
        Mix down to one channel.
    stream : int, optional
        Position among the file's audio streams; ``None`` = the first.
    align : bool
        Put sample 0 at the first video frame of the file (silence is inserted when the
        audio starts later, audio before the first frame is dropped), so that audio
        time ``i / rate`` and video time ``t / fps`` share one origin. Files without
        video, and ``align=False``, start at the track's first sample.

    Returns
    -------
    samples : ndarray of float32
        Shape ``(n,)`` when ``mono``, else ``(n, channels)``; values in ``[-1, 1]``.
    rate : int
        Their sample rate.

    Raises
    ------
    MediaError
        If the file is missing, not media, or has no (such) audio track.

    Examples
    --------
    >>> read_audio("missing.wav")
    Traceback (most recent call last):
    ...
    vdub_studio.core.errors.MediaError: Media file not found: missing.wav.
    """
    if rate is not None and int(rate) <= 0:
        raise ValueError(f"rate must be positive, got {rate}")
    with open_input(path) as container:
        st = _pick_stream(container, path, stream)
        out_rate = int(rate) if rate else int(st.rate)
        n_ch = 1 if mono else int(st.channels or 1)
    start = video_start(path) if align else None
    chunks = list(iter_audio(path, rate=out_rate, channels=n_ch, stream=stream, start=start))
    samples = np.concatenate(chunks) if chunks else np.zeros((0, n_ch), np.float32)
    # clipped: resampling a track that was already at full scale overshoots a little
    samples = np.clip(np.ascontiguousarray(samples, dtype=np.float32), -1.0, 1.0)
    return (samples[:, 0].copy() if mono else samples), out_rate
