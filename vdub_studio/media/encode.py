"""Writing video: H.264 MP4, ProRes MOV or a PNG sequence, with a chosen audio track.

Frame exactness
    Frame ``i`` gets timestamp ``i / fps``; the output holds exactly the frames written, at
    exactly ``fps``. H.264 uses B-frames, whose negative decode timestamps the MP4 muxer
    absorbs with an edit list, so the first frame is still shown at 0.

Audio
    The audio is cut to the video: samples ``[0, n_frames / fps)`` of the source are
    written; a longer source is trimmed, a shorter one is padded with silence. It is
    streamed in step with the video frames (interleaved), never read whole. PCM outputs keep
    an integer PCM source's depth and samples bit for bit (:func:`pcm_codec_for`): the
    samples are converted back with the exact inverse of the decoder's ``x / 2**(bits-1)``.
    AAC encoders prepend 1024 samples of "priming"; FFmpeg's AAC encoder stamps the first
    packet at ``-1024`` and the MP4 muxer writes an edit list that skips them, so decoded
    audio starts at 0 in sync with the first frame (the tests check the output with ffprobe).

Atomic output
    Everything is written to a temporary name beside the target and renamed onto it only
    once complete; an error or :class:`~vdub_studio.core.errors.Cancelled` leaves no
    partial output. An output path that cannot be written raises :class:`MediaError`
    when the writer is created, before any frame is encoded.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from fractions import Fraction
from pathlib import Path

import av
import numpy as np
from av.video.reformatter import ColorRange, Colorspace

from vdub_studio.core.atomic import atomic_path
from vdub_studio.core.errors import MediaError
from vdub_studio.core.safety import (FORMATS, PNG_SEQUENCE_NAME, SEQUENCE_FORMATS, CreatedPaths, part_name,
                                     remove_stale_parts)
from vdub_studio.core.progress import Progress, null_progress
from vdub_studio.core.timecode import frame_to_timecode, timecode_to_frame
from vdub_studio.media._container import DEFAULT_THREADS
from vdub_studio.media.audio import AudioLike, AudioSource, as_audio_source
from vdub_studio.media.decode import iter_frames
from vdub_studio.media.exr import check_transfer, write_exr
from vdub_studio.media.probe import ColourTags, probe

#: Video codec, pixel format and codec options of each movie format (mp4 is H.264, set up apart).
MOVIE_CODECS = {
    "prores": ("prores_ks", "yuv422p10le", {"profile": "3", "vendor": "apl0"}),         # ProRes 422 HQ
    "prores4444": ("prores_ks", "yuva444p10le", {"profile": "4", "vendor": "apl0"}),   # ProRes 4444
    "dnxhr": ("dnxhd", "yuv422p10le", {"profile": "dnxhr_hqx"}),                        # DNxHR HQX (10-bit 4:2:2)
}
X264_PRESETS = ("ultrafast", "superfast", "veryfast", "faster", "fast", "medium", "slow", "slower", "veryslow", "placebo")
#: Sample rates the AAC encoder accepts; other rates are resampled to 48 kHz.
AAC_RATES = (96000, 88200, 64000, 48000, 44100, 32000, 24000, 22050, 16000, 12000, 11025, 8000, 7350)
#: File name pattern of the frames of a PNG sequence, and of its audio.
PNG_PATTERN = "frame_{:06d}.png"
EXR_PATTERN = "frame_{:06d}.exr"
PNG_AUDIO = "audio.wav"


def _umask_mode(mode: int) -> int:
    """``mode`` with the process umask applied (temporary files are created private)."""
    mask = os.umask(0)
    os.umask(mask)
    return mode & ~mask


#: File suffixes each format is written under (lower case; ``""`` is a folder name without one).
FORMAT_SUFFIXES: dict[str, tuple[str, ...]] = {"mp4": (".mp4", ".m4v"), "prores": (".mov",), "prores4444": (".mov",),
                                               "dnxhr": (".mov",), "png": ("", ".png"), "png16": ("", ".png"),
                                               "exr": ("",)}


def is_sequence(fmt: str) -> bool:
    """Whether ``fmt`` is written as a folder of images (:data:`SEQUENCE_FORMATS`)."""
    return fmt in SEQUENCE_FORMATS


def format_for(path: str | os.PathLike) -> str:
    """Output format implied by a file name (see :data:`FORMAT_SUFFIXES`).

    Raises
    ------
    MediaError
        For a suffix none of the formats is written under (``.avi``, ``.xyz``):
        writing MP4 content under such a name would mislead every other program.

    Examples
    --------
    >>> format_for("out.mov"), format_for("frames"), format_for("out.mp4")
    ('prores', 'png', 'mp4')
    """
    suffix = Path(path).suffix.lower()
    for fmt, suffixes in FORMAT_SUFFIXES.items():
        if suffix in suffixes:
            return fmt
    raise MediaError(f"cannot tell the format of {Path(path).name} from {suffix!r}: use .mp4, .mov, or a folder "
                     "name for a PNG sequence")


#: PCM codec and sample format written for a source's sample format (PCM delivery keeps the source's bits).
_PCM_FOR = {"u8": ("pcm_s16le", "s16"), "s16": ("pcm_s16le", "s16"), "s24": ("pcm_s24le", "s32"),
            "s32": ("pcm_s32le", "s32"), "flt": ("pcm_s16le", "s16"), "dbl": ("pcm_s16le", "s16")}
_PCM_SCALE = {"s16": (32768.0, np.int16), "s32": (2147483648.0, np.int32)}


def pcm_codec_for(source: AudioSource) -> tuple[str, str]:
    """The PCM codec and sample format that carry ``source`` without losing bits.

    Integer PCM keeps its depth (16, 24 or 32 bits); float or compressed sources
    are written as 16-bit PCM.
    """
    if source.samples is not None:
        return "pcm_s16le", "s16"
    return _PCM_FOR.get(source.sample_format, ("pcm_s16le", "s16"))


#: Most channels a PCM output keeps as they are (7.1); a source with more is mixed to stereo.
PCM_MAX_CHANNELS = 8


def pcm_layout_for(source: AudioSource) -> tuple[int, str]:
    """Channel count and layout name of a PCM output of ``source``.

    Mono and stereo are kept; a multichannel file track (up to 7.1) keeps its
    channels and layout, so a surround stem comes out as it went in; anything
    else is mixed to stereo.
    """
    n = max(int(source.channels), 1)
    if n <= 2:
        return n, "mono" if n == 1 else "stereo"
    layout = source.layout
    if n <= PCM_MAX_CHANNELS and layout:
        return n, layout
    return 2, "stereo"


class _AudioTrack:
    """Encodes the samples of an audio source in step with the video frames."""

    def __init__(self, source: AudioSource, container, codec: str, fmt: str, rate: int, channels: int,
                 layout: str | None = None) -> None:
        self._container = container
        self._stream = container.add_stream(codec, rate=rate)
        self._layout = layout or ("mono" if channels == 1 else "stereo")
        self._stream.layout = self._layout
        if codec == "aac":
            self._stream.bit_rate = 96000 * channels
        self._format, self._rate, self._channels = fmt, rate, channels
        self._chunks = source.chunks(rate=rate, channels=channels)

        self._buffer = np.zeros((0, channels), np.float32)
        self._exhausted = False
        self.written = 0

    def _take(self, n: int) -> np.ndarray:
        parts, have = [self._buffer], len(self._buffer)
        while have < n and not self._exhausted:
            chunk = next(self._chunks, None)
            if chunk is None:
                self._exhausted = True
            else:
                parts.append(chunk)
                have += len(chunk)
        data = np.concatenate(parts) if len(parts) > 1 else self._buffer
        out, self._buffer = data[:n], data[n:]
        if len(out) < n:  # the source ended: silence up to the video's end
            out = np.concatenate([out, np.zeros((n - len(out), self._channels), np.float32)])
        return out

    def feed_until(self, n_samples: int) -> None:
        """Encode samples up to (not including) ``n_samples``."""
        n = n_samples - self.written
        if n <= 0:
            return
        data = np.clip(self._take(n), -1.0, 1.0)
        layout = self._layout
        if self._format in _PCM_SCALE:
            # the inverse of the decoder's int -> float (x / 2**(bits-1)): a PCM source comes back bit for bit
            scale, dtype = _PCM_SCALE[self._format]
            ints = np.clip(np.round(data.astype(np.float64) * scale), -scale, scale - 1)
            arr = ints.astype(dtype).reshape(1, -1)
        else:  # fltp: one plane per channel
            arr = np.ascontiguousarray(data.T)
        frame = av.AudioFrame.from_ndarray(arr, format=self._format, layout=layout)
        frame.sample_rate = self._rate
        frame.pts = self.written
        frame.time_base = Fraction(1, self._rate)
        self.written = n_samples
        self._mux(frame)

    def _mux(self, frame: av.AudioFrame | None) -> None:
        for packet in self._stream.encode(frame):
            self._container.mux(packet)

    def flush(self) -> None:
        self._mux(None)
        self.close()

    def close(self) -> None:
        """Stop reading the source (closes its file)."""
        close = getattr(self._chunks, "close", None)
        if close is not None:
            close()


class VideoWriter:
    """Write RGB frames to a video file (or PNG sequence), muxing an audio track.

    Parameters
    ----------
    path : path-like
        Output file (``.mp4``, ``.mov``) or folder (PNG sequence).
    fps : Fraction or int
        Frame rate, exact (``Fraction(30000, 1001)`` for 29.97).
    width, height : int
        Frame size of the arrays passed to :meth:`write`. H.264 and ProRes need even
        sizes: an odd width or height is padded by repeating the last column or row.
    format : {"mp4", "prores", "prores4444", "dnxhr", "png", "png16", "exr"}, optional
        ``"mp4"``: H.264 (libx264, yuv420p) + AAC. ``"prores"``: ProRes 422 HQ
        (prores_ks, yuv422p10le) + PCM in a ``.mov``; ``"prores4444"``: ProRes
        4444 (yuva444p10le); ``"dnxhr"``: DNxHR HQX (10-bit 4:2:2) in a ``.mov``.
        ``"png"``: a folder of ``frame_000000.png`` ... plus ``audio.wav`` (PCM)
        inside it; ``"png16"``: the same with 16-bit RGB images (VFX hand-off); ``"exr"``: the same
        with half-float scene-linear OpenEXR images ``frame_000000.exr`` ... (:mod:`vdub_studio.media.exr`:
        the source's transfer undone, its primaries, rate and timecode in each header). PCM keeps an integer
        PCM source's depth (16, 24 or 32 bit) and its samples bit for bit (see
        :func:`pcm_codec_for`); other sources are written as 16-bit. Default: from
        the suffix of ``path`` (see :func:`format_for`).
    crf : int
        x264 constant rate factor (0-51, lower is better); mp4 only.
    preset : str
        x264 preset; mp4 only.
    audio : AudioSource, path, (path, stream) or (samples, rate), optional
        The audio track to mux, cut or padded with silence to the video's length. Its
        sample rate and channels are kept: mono and stereo always, a file's surround
        layout (up to 7.1) in PCM (:func:`pcm_layout_for`; AAC and other counts are mixed
        to stereo), except that AAC resamples rates it does not support to 48 kHz.
    threads : int, optional
        Encoder threads (``0`` = FFmpeg's choice).
    overwrite : bool
        Whether an output that exists when the file is finished may be replaced (see
        :func:`~vdub_studio.core.atomic.atomic_path`); a folder holding anything but an
        earlier PNG sequence is never replaced.
    colour : ColourTags, optional
        The source's colour tags (:attr:`MediaInfo.colour`): the output is tagged
        with exactly these (unspecified stays unspecified) and RGB frames are
        converted with its matrix and range, as the decoder converted them. Without
        it, RGB frames are converted with BT.709 to limited range and tagged so.
    timecode : str, optional
        Start timecode of the first frame (``"01:00:00:00"``, ``";"`` before the
        frames for drop-frame), written as the movie's ``tmcd`` track.

    Raises
    ------
    MediaError
        If the output cannot be written, or the audio source cannot be read.
    ValueError
        If a parameter is out of range.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> out = pathlib.Path(tempfile.mkdtemp()) / "grey.mp4"
    >>> with VideoWriter(out, fps=25, width=64, height=48) as writer:
    ...     for _ in range(5):
    ...         writer.write(np.full((48, 64, 3), 128, np.uint8))
    >>> probe(out).n_frames
    5
    """

    def __init__(
        self,
        path: str | os.PathLike,
        *,
        fps: Fraction | int,
        width: int,
        height: int,
        format: str | None = None,
        crf: int = 18,
        preset: str = "medium",
        audio: AudioLike | None = None,
        threads: int | None = None,
        overwrite: bool = True,
        colour: ColourTags | None = None,
        timecode: str | None = None,
    ) -> None:
        self.path = Path(path)
        self.colour = colour
        self.timecode = timecode
        self._overwrite = bool(overwrite)
        self.format = format_for(self.path) if format is None else format
        if self.format not in FORMATS:
            raise ValueError(f"format must be one of {FORMATS}, got {format!r}")
        self.fps = Fraction(fps)
        if self.fps <= 0:
            raise ValueError(f"fps must be positive, got {fps}")
        if int(width) < 1 or int(height) < 1:
            raise ValueError(f"width and height must be positive, got {width}x{height}")
        if not 0 <= int(crf) <= 51:
            raise ValueError(f"crf must be in 0..51, got {crf}")
        if preset not in X264_PRESETS:
            raise ValueError(f"preset must be one of {X264_PRESETS}, got {preset!r}")
        self.width, self.height = int(width), int(height)
        self.n_frames = 0
        source = None if audio is None else as_audio_source(audio).check()
        threads = DEFAULT_THREADS if threads is None else int(threads)
        self._stack = contextlib.ExitStack()
        self._closed = False
        self._audio: _AudioTrack | None = None
        self._wav = None
        try:
            self._open(source, int(crf), preset, threads)
        except BaseException as exc:
            self._stack.__exit__(type(exc), exc, exc.__traceback__)
            if isinstance(exc, OSError):
                raise MediaError(f"Cannot write {self.path}: {exc.strerror or exc}.") from None
            if isinstance(exc, av.FFmpegError):
                raise MediaError(f"Cannot write {self.path}: {exc.strerror or exc}.") from None
            raise

    # -- set-up ---------------------------------------------------------------------------
    def _check_target(self) -> None:
        parent = self.path.parent
        for anc in (parent, *parent.parents):
            if anc.exists():
                if not anc.is_dir():
                    raise MediaError(f"Cannot write {self.path}: {anc} is not a folder.")
                if not os.access(anc, os.W_OK | os.X_OK):
                    raise MediaError(f"Cannot write {self.path}: folder {anc} is not writable.")
                break
        if is_sequence(self.format):
            if self.path.exists() and not self.path.is_dir():
                raise MediaError(f"Cannot write a PNG sequence to {self.path}: it is a file, not a folder.")
        elif self.path.is_dir():
            raise MediaError(f"Cannot write {self.path}: it is a folder.")

    def _open(self, source: AudioSource | None, crf: int, preset: str, threads: int) -> None:
        self._check_target()
        if is_sequence(self.format):
            self._open_png(source)
            return
        tmp = self._stack.enter_context(atomic_path(self.path, suffix=".mp4" if self.format == "mp4" else ".mov",
                                                       replace=self._overwrite))
        os.chmod(tmp, _umask_mode(0o666))
        muxer = "mp4" if self.format == "mp4" else "mov"
        options = {"movflags": "+faststart"} if muxer == "mp4" else {}
        self._container = av.open(str(tmp), mode="w", format=muxer, container_options=options)
        self._stack.callback(self._container.close)
        w, h = self.width + self.width % 2, self.height + self.height % 2
        if self.format == "mp4":
            vs = self._container.add_stream("libx264", rate=self.fps)
            vs.pix_fmt = "yuv420p"
            vs.options = {"crf": str(crf), "preset": preset}
        else:
            codec, pix_fmt, options = MOVIE_CODECS[self.format]
            vs = self._container.add_stream(codec, rate=self.fps)
            vs.pix_fmt = pix_fmt
            vs.options = dict(options)
        if self.timecode:
            vs.metadata["timecode"] = self.timecode  # the mov/mp4 muxer writes it as a tmcd track
        vs.width, vs.height = w, h
        cc = vs.codec_context
        if self.colour is None:
            # our own RGB: converted with the BT.709 matrix to limited range, and tagged so
            cc.colorspace, cc.color_primaries, cc.color_trc, cc.color_range = 1, 1, 1, ColorRange.MPEG
            self._matrix, self._range = Colorspace.ITU709, ColorRange.MPEG
        else:
            # the source's tags, copied, never invented; RGB converted back as the decoder read it
            c = self.colour
            cc.colorspace, cc.color_primaries, cc.color_trc, cc.color_range = c.matrix, c.primaries, c.transfer, c.range
            self._matrix = c.matrix if c.matrix not in (0, 2) else None
            self._range = ColorRange.JPEG if c.range == 2 else ColorRange.MPEG
        self._pix_fmt = vs.pix_fmt
        vs.time_base = 1 / self.fps
        vs.codec_context.time_base = 1 / self.fps
        vs.codec_context.thread_count = threads
        self._video = vs
        if source is not None:
            rate = source.sample_rate
            if self.format == "mp4":
                rate = rate if rate in AAC_RATES else 48000
                channels = min(max(source.channels, 1), 2)
                self._audio = _AudioTrack(source, self._container, "aac", "fltp", rate, channels)
            else:
                channels, layout = pcm_layout_for(source)
                self._audio = _AudioTrack(source, self._container, *pcm_codec_for(source), rate, channels, layout)
            self._stack.callback(self._audio.close)

    def _open_png(self, source: AudioSource | None) -> None:
        created = CreatedPaths()
        created.mkdir(self.path.parent)
        self._stack.callback(created.remove)  # the folders made for the output (popped on success)
        remove_stale_parts(self.path)
        tmp = Path(tempfile.mkdtemp(prefix=part_name(self.path), suffix=".part", dir=self.path.parent))
        os.chmod(tmp, _umask_mode(0o777))
        self._tmpdir = tmp
        self._stack.callback(self._discard_tmpdir)  # popped on success
        if self.format == "exr":
            self._open_exr()
        else:
            self._png = av.CodecContext.create("png", "w")
            self._png_fmt = "rgb48be" if self.format == "png16" else "rgb24"
            self._png.width, self._png.height, self._png.pix_fmt = self.width, self.height, self._png_fmt
            self._png.time_base = 1 / self.fps
        if source is not None:
            self._wav = av.open(str(tmp / PNG_AUDIO), mode="w", format="wav")
            self._stack.callback(self._wav.close)
            channels, layout = pcm_layout_for(source)
            self._audio = _AudioTrack(source, self._wav, *pcm_codec_for(source), source.sample_rate, channels, layout)
            self._stack.callback(self._audio.close)

    def _open_exr(self) -> None:
        """What every EXR frame's header says: the curve undone, the primaries, the rate, the start timecode."""
        colour = self.colour or ColourTags(primaries=1, transfer=1, matrix=1, range=1)  # our own RGB is BT.709
        self._exr_curve = check_transfer(colour.transfer)
        self._exr_primaries = colour.primaries
        self._png_fmt = "rgb48le"
        self._exr_tc: tuple[int, bool] | None = None
        if self.timecode:
            try:
                self._exr_tc = (timecode_to_frame(self.timecode, self.fps), ";" in self.timecode)
            except ValueError:
                self._exr_tc = None  # a malformed source label is not carried (as in a movie's tmcd track)

    def _exr_timecode(self, n: int) -> tuple[int, int, int, int, bool] | None:
        if self._exr_tc is None:
            return None
        start, drop = self._exr_tc
        label = frame_to_timecode(start + n, self.fps, drop_frame=drop)
        hh, mm, ss, ff = (int(v) for v in label.replace(";", ":").split(":"))
        return hh, mm, ss, ff, drop

    def _discard_tmpdir(self) -> None:
        shutil.rmtree(self._tmpdir, ignore_errors=True)

    # -- writing --------------------------------------------------------------------------
    def write(self, rgb: np.ndarray) -> None:
        """Append one frame: a ``uint8`` array of shape ``(height, width, 3)``, RGB."""
        if self._closed:
            raise ValueError("VideoWriter is closed")
        rgb = np.asarray(rgb)
        if rgb.dtype != np.uint8 or rgb.shape != (self.height, self.width, 3):
            raise ValueError(
                f"frame must be uint8 of shape {(self.height, self.width, 3)}, got {rgb.dtype} {rgb.shape}"
            )
        if is_sequence(self.format):
            self._write_image(av.VideoFrame.from_ndarray(np.ascontiguousarray(rgb), format="rgb24"))
        else:
            if self.width % 2 or self.height % 2:
                rgb = np.pad(rgb, ((0, self.height % 2), (0, self.width % 2), (0, 0)), mode="edge")
            frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(rgb), format="rgb24").reformat(
                format=self._pix_fmt, dst_colorspace=self._matrix, dst_color_range=self._range
            )
            self._encode(frame)
        self._written()

    def write_frame(self, frame: av.VideoFrame) -> None:
        """Append one decoded frame as it is (its own pixel format; no trip through RGB).

        A frame already in the encoder's pixel format (yuv420p into H.264,
        yuv422p10le into ProRes 422) is encoded sample for sample; another is
        converted by swscale with its own matrix and range. PNG sequences take
        it through RGB.
        """
        if self._closed:
            raise ValueError("VideoWriter is closed")
        if (frame.width, frame.height) != (self.width, self.height):
            raise ValueError(f"frame must be {self.width}x{self.height}, got {frame.width}x{frame.height}")
        if is_sequence(self.format):
            self._write_image(frame)
            self._written()
            return
        if self.width % 2 or self.height % 2:
            from vdub_studio.media.decode import frame_to_rgb

            self.write(frame_to_rgb(frame))
            return
        if frame.format.name != self._pix_fmt:
            space = frame.colorspace if frame.colorspace not in (0, 2) else None
            rng = ColorRange.JPEG if frame.color_range == 2 else ColorRange.MPEG
            frame = frame.reformat(format=self._pix_fmt, src_colorspace=space, dst_colorspace=space,
                                   src_color_range=rng, dst_color_range=rng)
        self._encode(frame)
        self._written()

    def _write_image(self, frame: av.VideoFrame) -> None:
        """One image of a sequence, converted to its RGB depth as the decoder would (the frame's own matrix)."""
        if frame.format.name != self._png_fmt:
            space = frame.colorspace if frame.colorspace not in (0, 2) else None
            rng = ColorRange.JPEG if frame.color_range == 2 else None
            frame = frame.reformat(format=self._png_fmt, src_colorspace=space, src_color_range=rng)
        if self.format == "exr":
            write_exr(self._tmpdir / EXR_PATTERN.format(self.n_frames), frame.to_ndarray(), curve=self._exr_curve,
                      primaries=self._exr_primaries, fps=self.fps, timecode=self._exr_timecode(self.n_frames))
            return
        frame.pts = self.n_frames
        data = b"".join(bytes(p) for p in self._png.encode(frame))
        (self._tmpdir / PNG_PATTERN.format(self.n_frames)).write_bytes(data)

    def _encode(self, frame: av.VideoFrame) -> None:
        frame.pts = self.n_frames
        frame.time_base = self._video.codec_context.time_base
        for packet in self._video.encode(frame):
            self._container.mux(packet)

    def _written(self) -> None:
        self.n_frames += 1
        if self._audio is not None:
            self._audio.feed_until(self._audio_end(self.n_frames))

    def _audio_end(self, n_frames: int) -> int:
        return round(Fraction(n_frames) / self.fps * self._audio._rate)

    def close(self) -> None:
        """Finish the file and move it onto :attr:`path` (idempotent)."""
        if self._closed:
            return
        self._closed = True
        try:
            if self.n_frames == 0:
                raise MediaError(f"No frame was written to {self.path}.")
            if not is_sequence(self.format):
                for packet in self._video.encode(None):
                    self._container.mux(packet)
            if self._audio is not None:
                self._audio.feed_until(self._audio_end(self.n_frames))
                self._audio.flush()
            if is_sequence(self.format):
                if self._wav is not None:
                    self._wav.close()
                self._publish_dir()
        except BaseException as exc:
            self._stack.__exit__(type(exc), exc, exc.__traceback__)
            if isinstance(exc, av.FFmpegError):
                raise MediaError(f"Cannot write {self.path}: {exc.strerror or exc}.") from None
            raise
        self._stack.close()

    def _publish_dir(self) -> None:
        """Move the finished sequence onto :attr:`path`: a new folder, an empty one, or an old sequence.

        A folder holding anything but a PNG sequence is never replaced (the
        commands refuse it before any work; this is the last guard).
        """
        old = None
        if self.path.exists():
            if not self.path.is_dir():
                raise MediaError(f"Cannot write a PNG sequence to {self.path}: it is a file, not a folder.")
            entries = [e.name for e in self.path.iterdir()]
            if entries:
                if not all(PNG_SEQUENCE_NAME.match(n) for n in entries) or not any(
                        n.startswith("frame_") for n in entries):
                    raise MediaError(f"Cannot write a PNG sequence to {self.path}: the folder holds other files.")
                if not self._overwrite:
                    raise MediaError(f"Cannot write a PNG sequence to {self.path}: a sequence appeared there while "
                                     "this run was writing (another run?); it was kept; pass --overwrite.")
                old = Path(tempfile.mkdtemp(prefix=part_name(self.path), suffix=".part", dir=self.path.parent))
                os.replace(self.path, old / "previous")
        try:
            os.replace(self._tmpdir, self.path)  # rename(2) may replace an empty folder
        except BaseException:
            if old is not None:
                os.replace(old / "previous", self.path)
                old.rmdir()
            raise
        self._stack.pop_all()  # nothing left to discard
        self._stack = contextlib.ExitStack()
        if old is not None:  # the previous sequence, only frame files and its audio (checked above)
            shutil.rmtree(old, ignore_errors=True)

    def abort(self) -> None:
        """Stop and delete everything written so far (idempotent)."""
        if self._closed:
            return
        self._closed = True
        exc = MediaError("aborted")
        self._stack.__exit__(type(exc), exc, None)

    def __enter__(self) -> "VideoWriter":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


def transcode_passthrough(
    src: str | os.PathLike,
    dst: str | os.PathLike,
    *,
    audio: AudioLike | None | bool = None,
    format: str | None = None,
    fps: Fraction | int | None = None,
    crf: int = 18,
    preset: str = "medium",
    threads: int | None = None,
    progress: Progress | None = None,
) -> Path:
    """Re-encode a video untouched: every timeline frame of ``src`` into ``dst``.

    Parameters
    ----------
    src : path-like
        The video (a variable-rate one is put on its constant-rate timeline).
    dst : path-like
        Output file or folder (see :class:`VideoWriter`).
    audio : AudioSource, path, (path, stream), (samples, rate), None or False
        Track to mux. ``None`` (default) keeps the first audio track of ``src`` when it
        has one; ``False`` writes no audio.
    format, crf, preset, threads
        As for :class:`VideoWriter`.
    fps : Fraction or int, optional
        Timeline rate; defaults to the rate of ``src``.
    progress : Progress, optional
        Updated once per frame; cancelling deletes the partial output.

    Returns
    -------
    Path
        ``dst``.

    Raises
    ------
    MediaError
        If ``src`` or the audio cannot be read or ``dst`` cannot be written.
    """
    progress = progress or null_progress()
    info = probe(src)
    if audio is None:
        audio = AudioSource.from_file(src) if info.has_audio else None
    elif audio is False:
        audio = None
    rate = info.fps if fps is None else Fraction(fps)
    width, height = info.display_size
    with VideoWriter(
        dst, fps=rate, width=width, height=height, format=format, crf=crf, preset=preset, audio=audio, threads=threads
    ) as writer:
        for _, rgb in iter_frames(src, fps=rate, progress=progress, threads=threads):
            writer.write(rgb)
    return Path(dst)
