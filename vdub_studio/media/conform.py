"""Assembling one picture from runs of frames of several files, copying packets where the codec allows.

A reel is delivered as the picture with some shots replaced by their dubbed
renders (``docs/reels.md``, "Delivery"). Untouched frames must come out as
the decoded picture, bit for bit, and the only way to promise that with a
lossy codec is not to re-encode them: their compressed packets are copied
into the output. :func:`assemble` writes a list of :class:`Run` s, each a
range of output frames taken from a range of one file's frames, and for each
run decides:

- **copy** when the file's video is already the delivery codec (same codec,
  profile, pixel format and size; for H.264 also the same parameter sets as
  the output's encoder), it has one packet per timeline frame, and the run's
  packets decode on their own: for the intra-only ProRes and DNxHR that is
  every run; for H.264 the run must start on a keyframe and its packets must be
  a contiguous block in decode order (a closed GOP that ends where the run
  ends);
- **encode** otherwise: the frames are decoded to RGB and encoded like
  :class:`~vdub_studio.media.encode.VideoWriter` does (BT.709, limited range),
  by an encoder started for the run, so that the run begins with a keyframe
  and copied runs after it are not disturbed.

Every decision is returned (:class:`AssembleResult`), so the caller can say
what was re-encoded and why. The audio track is a file muxed as it is: its
packets are copied when the container holds its codec (PCM in MOV, AAC in
MP4), else it is decoded and encoded (PCM of the same depth in MOV, AAC in
MP4). It is interleaved with the video as it is written, so memory does not
grow with the length of the reel. A start timecode is written as the MOV/MP4
``tmcd`` track. The output is written under a temporary name and renamed
when complete (:func:`~vdub_studio.core.atomic.atomic_path`).
"""

from __future__ import annotations

import os
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import av
import numpy as np
from av.video.reformatter import ColorRange, Colorspace

from vdub_studio.core.atomic import atomic_path
from vdub_studio.core.errors import MediaError
from vdub_studio.core.progress import Progress, null_progress
from vdub_studio.media._container import open_input, video_stream
from vdub_studio.media.decode import iter_frames
from vdub_studio.media.probe import probe, video_index
from vdub_studio.media.timeline import timeline_mapping


@dataclass(frozen=True)
class DeliveryCodec:
    """How one delivery codec is encoded, and what a file's stream must be for its packets to be copied."""

    name: str
    encoder: str
    decoder: str            #: FFmpeg's decoder name of a stream whose packets can be copied
    profile: str | None     #: FFmpeg's profile name such a stream must have (None: any)
    pix_fmt: str
    muxer: str
    suffixes: tuple[str, ...]
    options: tuple[tuple[str, str], ...]
    intra: bool             #: every frame a keyframe: any run can be copied
    min_size: tuple[int, int] = (1, 1)   #: smallest frame the encoder takes


#: The delivery codecs (``reel render --codec``).
CODECS: dict[str, DeliveryCodec] = {
    "mp4": DeliveryCodec("mp4", "libx264", "h264", None, "yuv420p", "mp4", (".mp4", ".m4v"),
                         (("crf", "18"), ("preset", "medium")), False),
    "prores_hq": DeliveryCodec("prores_hq", "prores_ks", "prores", "HQ", "yuv422p10le", "mov", (".mov",),
                               (("profile", "3"), ("vendor", "apl0")), True),
    "dnxhr_hqx": DeliveryCodec("dnxhr_hqx", "dnxhd", "dnxhd", "DNXHR HQX", "yuv422p10le", "mov", (".mov",),
                               (("profile", "dnxhr_hqx"),), True, (256, 120)),
}

#: PCM codecs a MOV holds as they are (their packets are copied).
_MOV_PCM = {"pcm_s16le", "pcm_s16be", "pcm_s24le", "pcm_s24be", "pcm_s32le", "pcm_s32be", "pcm_f32le", "pcm_f32be"}


def codec_spec(name: str) -> DeliveryCodec:
    """The :class:`DeliveryCodec` called ``name``.

    Raises
    ------
    MediaError
        For a name that is not one of :data:`CODECS`.

    Examples
    --------
    >>> codec_spec("prores_hq").encoder
    'prores_ks'
    """
    try:
        return CODECS[name]
    except (KeyError, TypeError):
        raise MediaError(f"unknown codec {name!r}: use one of {', '.join(CODECS)}") from None


@dataclass(frozen=True)
class Run:
    """Output frames ``[start, stop)`` taken from ``source``'s timeline frames from ``offset`` on."""

    start: int
    stop: int
    source: Path
    offset: int = 0
    label: str = ""

    @property
    def frames(self) -> int:
        """Length in frames."""
        return self.stop - self.start


@dataclass(frozen=True)
class RunResult:
    """How one run was written: ``mode`` is ``"copy"`` or ``"encode"``, ``reason`` why it was encoded."""

    run: Run
    mode: str
    reason: str = ""


@dataclass(frozen=True)
class AssembleResult:
    """What :func:`assemble` wrote.

    Attributes
    ----------
    output : Path
    frames : int
    runs : tuple of RunResult
    audio : str
        ``"copied <codec>"``, ``"encoded <codec> from <codec>"`` or ``"none"``.
    timecode : str or None
        The start timecode written.
    """

    output: Path
    frames: int
    runs: tuple[RunResult, ...]
    audio: str
    timecode: str | None

    @property
    def copied_frames(self) -> int:
        """Frames whose packets were copied."""
        return sum(r.run.frames for r in self.runs if r.mode == "copy")

    @property
    def encoded_frames(self) -> int:
        """Frames that were decoded and encoded."""
        return sum(r.run.frames for r in self.runs if r.mode == "encode")


# ------------------------------------------------------------------ what can be copied


@dataclass
class _Packets:
    """Decode-order facts of one file's video packets (no decoding): enough to say which runs copy."""

    codec: str
    profile: str | None
    pix_fmt: str | None
    size: tuple[int, int]
    extradata: bytes
    colour: tuple[int, int, int, int]   #: colorspace, primaries, transfer, range (FFmpeg's numbers)
    pos: np.ndarray        #: decode-order position of each frame (presentation order)
    key: np.ndarray        #: keyframe flag by decode-order position
    one_to_one: bool       #: one packet per timeline frame, on the timeline's rate

    @classmethod
    def scan(cls, path: Path, fps: Fraction) -> "_Packets":
        """The facts of ``path``'s video; its packets are read (not decoded) only for a codec with inter frames."""
        info = probe(path)
        index = video_index(path)
        with open_input(path) as c:
            vs = video_stream(c, path)
            cc = vs.codec_context
            facts = (cc.name, cc.profile, vs.format.name if vs.format else None, (cc.width, cc.height),
                     parameter_sets(bytes(cc.extradata or b"")),
                     (int(cc.colorspace), int(cc.color_primaries), int(cc.color_trc), int(cc.color_range)))
            if av.codec.Codec(cc.name, "r").intra_only:   # decode order is presentation order, all keyframes
                n_packets = len(index.pts)
                pos, key = np.arange(n_packets), np.ones(n_packets, bool)
            else:
                pts, keys = [], []
                for p in c.demux(vs):
                    if p.pts is not None:
                        pts.append(int(p.pts))
                        keys.append(bool(p.is_keyframe))
                order = np.argsort(np.asarray(pts, np.int64), kind="stable")
                pos = np.empty(len(pts), np.int64)
                pos[order] = np.arange(len(pts))
                key = np.asarray(keys, bool)
        n = info.timeline_frames
        one = (not info.is_vfr and Fraction(info.fps) == Fraction(fps) and len(pos) == n and info.rotation == 0
               and np.array_equal(timeline_mapping(path), np.arange(n)))
        return cls(*facts, pos=pos, key=key, one_to_one=bool(one))

    def why_not(self, spec: DeliveryCodec, size: tuple[int, int], extradata: bytes, a: int, b: int) -> str:
        """Why frames ``[a, b)`` cannot be copied into a ``spec`` output ("" when they can)."""
        if self.codec != spec.decoder or (spec.profile is not None and self.profile != spec.profile):
            have = self.codec + (f" {self.profile}" if self.profile else "")
            return f"it is {have}, not {spec.name}"
        if self.pix_fmt != spec.pix_fmt and spec.decoder != "h264":
            return f"its pixels are {self.pix_fmt}, not {spec.pix_fmt}"
        if self.size != size:
            return f"its frames are {self.size[0]}x{self.size[1]}, not {size[0]}x{size[1]}"
        if not self.one_to_one:
            return "it does not hold one frame per timeline frame at the reel's rate"
        if spec.decoder == "h264" and self.extradata != extradata:
            return "its H.264 parameter sets differ from the output encoder's"
        if not spec.intra:
            if b > len(self.pos):
                return "it is shorter than the run"
            p = self.pos[a:b]
            if not self.key[self.pos[a]]:
                return f"frame {a} is not a keyframe"
            if p.min() != self.pos[a] or p.max() - p.min() != b - a - 1:
                return "its group of pictures does not end where the run ends"
        return ""


#: The colour description written when the picture gives none to copy: BT.709, limited range (as VideoWriter).
BT709 = (1, 1, 1, int(ColorRange.MPEG))


def parameter_sets(extradata: bytes) -> bytes:
    """The SPS and PPS NAL units of H.264 extradata (``avcC`` or Annex B), joined, so both forms compare.

    Examples
    --------
    >>> parameter_sets(bytes.fromhex("0000000167aa00000168bb")) == parameter_sets(
    ...     bytes.fromhex("01640015ffe1000267aa01000268bb"))
    True
    """
    units: list[bytes] = []
    if len(extradata) > 6 and extradata[0] == 1:   # avcC: counted, length-prefixed SPS then PPS
        i, n = 6, extradata[5] & 0x1F
        for count_at in (None, -1):
            if count_at is not None:
                if i >= len(extradata):
                    break
                n, i = extradata[i], i + 1
            for _ in range(n):
                size = int.from_bytes(extradata[i:i + 2], "big")
                units.append(extradata[i + 2:i + 2 + size])
                i += 2 + size
    else:
        units = [u.lstrip(b"\x00") for u in extradata.split(b"\x00\x00\x01") if u.strip(b"\x00")]
    return b"|".join(u.rstrip(b"\x00") for u in units)


def _encoder_extradata(spec: DeliveryCodec, size: tuple[int, int], fps: Fraction, colour) -> bytes:
    """The parameter sets the output's encoder writes, for comparison with a file's."""
    cc = _new_encoder(spec, size, fps, colour)
    cc.open()
    return parameter_sets(bytes(cc.extradata or b""))


def _new_encoder(spec: DeliveryCodec, size: tuple[int, int], fps: Fraction, colour) -> av.VideoCodecContext:
    cc = av.CodecContext.create(spec.encoder, "w")
    cc.width, cc.height = size
    cc.pix_fmt = spec.pix_fmt
    cc.time_base = 1 / Fraction(fps)
    cc.framerate = Fraction(fps)
    cc.colorspace, cc.color_primaries, cc.color_trc, cc.color_range = colour
    cc.options = dict(spec.options)
    cc.flags |= int(av.codec.context.Flags.global_header)
    return cc


def plan_runs(runs: Sequence[Run], spec: DeliveryCodec, *, fps: Fraction, size: tuple[int, int],
              reference: Path | None = None) -> tuple[list[RunResult], tuple[int, int, int, int]]:
    """Decide, for every run, whether its packets are copied or its frames encoded (see the module's text).

    Returns the plan and the output's colour description: the ``reference``'s
    (the picture's) when it is in the delivery codec, so copied and encoded
    frames carry the same description and an H.264 encoder writes the same
    parameter sets as the picture's encoder did; else BT.709, limited range.

    Raises
    ------
    MediaError
        If a source cannot be read or is shorter than its run.
    """
    scans: dict[Path, _Packets] = {}
    colour = BT709
    if reference is not None and not Path(reference).is_dir():
        scans[Path(reference)] = scan = _Packets.scan(Path(reference), fps)
        colour = scan.colour if scan.codec == spec.decoder else BT709
    extradata = _encoder_extradata(spec, size, fps, colour) if spec.decoder == "h264" else b""
    plan = []
    for run in runs:
        n = source_frames(run.source)
        if run.offset < 0 or run.offset + run.frames > n:
            raise MediaError(f"{run.source.name} holds {n} frames; {run.label or 'a run'} needs frames "
                             f"{run.offset}-{run.offset + run.frames - 1}")
        if run.source.is_dir():
            plan.append(RunResult(run, "encode", "it is a PNG sequence"))
            continue
        if run.source not in scans:
            scans[run.source] = _Packets.scan(run.source, fps)
        why = scans[run.source].why_not(spec, size, extradata, run.offset, run.offset + run.frames)
        plan.append(RunResult(run, "encode" if why else "copy", why))
    return plan, colour


def sequence_frames(folder: Path) -> int:
    """How many frames a PNG sequence folder holds (``frame_000000.png`` on, without a hole)."""
    from vdub_studio.media.encode import PNG_PATTERN

    n = 0
    while (folder / PNG_PATTERN.format(n)).is_file():
        n += 1
    return n


def read_sequence_frame(folder: Path, k: int) -> np.ndarray:
    """Frame ``k`` of a PNG sequence as RGB ``uint8`` (PyAV's PNG decoder, as the sequence was written).

    Raises
    ------
    MediaError
        If the frame is missing or not a PNG.
    """
    from vdub_studio.media.encode import PNG_PATTERN

    path = Path(folder) / PNG_PATTERN.format(k)
    try:
        with av.open(str(path)) as c:
            for frame in c.decode(video=0):
                return np.ascontiguousarray(frame.to_ndarray(format="rgb24"))
    except (av.FFmpegError, OSError) as exc:
        raise MediaError(f"cannot read frame {k} of the sequence {Path(folder).name}: {exc}") from None
    raise MediaError(f"frame {k} of the sequence {Path(folder).name} holds no picture")


def source_frames(path: Path) -> int:
    """Timeline frames of a video file, or frames of a PNG sequence folder."""
    return sequence_frames(path) if Path(path).is_dir() else probe(path).timeline_frames


def source_frame(path: str | os.PathLike, k: int) -> np.ndarray:
    """Timeline frame ``k`` of a video file or a PNG sequence folder, as RGB ``uint8``.

    Raises
    ------
    MediaError
        If the file cannot be read or has no frame ``k``.
    """
    path = Path(path)
    if path.is_dir():
        return read_sequence_frame(path, k)
    for _, rgb in iter_frames(path, start=k, stop=k + 1):
        return rgb
    raise MediaError(f"{path.name} has no frame {k}")


def _iter_source(path: Path, start: int, stop: int, fps: Fraction) -> Iterator[tuple[int, np.ndarray]]:
    if Path(path).is_dir():
        for k in range(start, stop):
            yield k, read_sequence_frame(Path(path), k)
    else:
        yield from iter_frames(path, start=start, stop=stop, fps=fps)


def audio_codec(path: str | os.PathLike) -> str:
    """FFmpeg's codec name of the first audio track of ``path``.

    Raises
    ------
    MediaError
        If the file cannot be read or has no audio track.
    """
    with open_input(path) as c:
        if not c.streams.audio:
            raise MediaError(f"{Path(path).name} has no audio track")
        return str(c.streams.audio[0].codec_context.name)


# ------------------------------------------------------------------ writing


class _CopySource:
    """One file's video packets in decode order, handed out run by run (one forward pass per file).

    A run that starts before what was already handed out (the same render used
    twice) reads the file again from its start.
    """

    def __init__(self, path: Path, fps: Fraction) -> None:
        self._path = path
        self._name = path.name
        self._pts = video_index(path).pts
        self._fps = Fraction(fps)
        self._container = None
        self._open()

    def _open(self) -> None:
        if self._container is not None:
            self._container.close()
        self._container = open_input(self._path)
        self._stream = video_stream(self._container, self._path)
        self._packets = self._container.demux(self._stream)
        self._done = 0   # frames before this one have been handed out (or skipped)
        # H.264 from MP4/MOV is length-prefixed; the output's muxer takes Annex B, as its encoder writes it
        extradata = bytes(self._stream.codec_context.extradata or b"")
        self._annexb = None
        if self._stream.codec_context.name == "h264" and extradata[:1] == b"\x01":
            from av.bitstream import BitStreamFilterContext

            self._annexb = BitStreamFilterContext("h264_mp4toannexb", self._stream)

    def _frames(self, ticks: int, tb: Fraction) -> int:
        """Timestamp ``ticks`` as a frame count from the file's first frame."""
        return int(round((ticks - int(self._pts[0])) * tb * self._fps))

    def packets(self, a: int, b: int) -> Iterator[tuple[int, int, av.Packet]]:
        """``(frame, dts_frame, packet)`` for the packets of frames ``[a, b)``, a contiguous block in decode order."""
        if a < self._done:
            self._open()
        self._done = b
        taken = 0
        while taken < b - a:
            p = next(self._packets, None)
            if p is None:
                raise MediaError(f"{self._name} ended inside frames {a}-{b - 1}")
            if p.pts is None:
                continue
            k = int(np.searchsorted(self._pts, p.pts))
            if k < a:
                continue
            if k >= b:
                raise MediaError(f"{self._name}: a packet of frame {k} sits inside frames {a}-{b - 1} in decode order")
            tb = Fraction(p.time_base)
            dk = self._frames(p.dts, tb) if p.dts is not None else k
            for q in (self._annexb.filter(p) if self._annexb is not None else [p]):
                yield k, dk, q
            taken += 1

    def close(self) -> None:
        self._container.close()


def _to_frame(rgb: np.ndarray, pix_fmt: str, size: tuple[int, int], colour) -> av.VideoFrame:
    """RGB to the encoder's pixels with the matrix its colour description names (the decoder's inverse)."""
    w, h = size
    if rgb.shape[1] != w or rgb.shape[0] != h:   # an odd size padded to even, as VideoWriter does
        rgb = np.pad(rgb, ((0, h - rgb.shape[0]), (0, w - rgb.shape[1]), (0, 0)), mode="edge")
    matrix = Colorspace.ITU709 if colour[0] == 1 else Colorspace.DEFAULT
    full = colour[3] == int(ColorRange.JPEG)
    return av.VideoFrame.from_ndarray(np.ascontiguousarray(rgb), format="rgb24").reformat(
        format=pix_fmt, dst_colorspace=matrix, dst_color_range=ColorRange.JPEG if full else ColorRange.MPEG)


class _Audio:
    """The audio file's packets (copied) or frames (encoded), muxed up to a time as the video advances."""

    def __init__(self, path: Path, container, muxer: str, offset_s: float) -> None:
        self._in = open_input(path)
        if not self._in.streams.audio:
            self._in.close()
            raise MediaError(f"{path} has no audio track")
        src = self._in.streams.audio[0]
        name = src.codec_context.name
        self._out = container
        self._offset_s = float(offset_s)
        self.copy = (muxer == "mov" and name in _MOV_PCM) or (muxer == "mp4" and name == "aac")
        if self.copy:
            self._stream = container.add_stream_from_template(src)
            self.description = f"copied {name}"
            self._source = self._in.demux(src)
        else:
            from vdub_studio.media.audio import AudioSource
            from vdub_studio.media.encode import AAC_RATES, pcm_codec_for

            if muxer == "mov":   # PCM of the source's depth, as every PCM export (media/encode.py)
                codec, fmt = pcm_codec_for(AudioSource.from_file(path))
                rate = src.rate
            else:
                codec, fmt = "aac", "fltp"
                rate = src.rate if src.rate in AAC_RATES else 48000
            layout = src.layout.name if src.channels <= 2 or muxer == "mov" else "stereo"
            self._stream = container.add_stream(codec, rate=rate)
            self._stream.layout = layout
            if codec == "aac":
                self._stream.bit_rate = 96000 * min(src.channels, 2)
            self._resampler = av.AudioResampler(format=fmt, layout=layout, rate=rate)
            self._rate = rate
            self._written = 0
            self.description = f"encoded {codec} from {name}"
            self._source = self._in.decode(src)
        self._pending: av.Packet | None = None
        self._done = False

    def _next_packets(self) -> Iterator[av.Packet]:
        if self.copy:
            p = next(self._source, None)
            if p is None:
                self._done = True
                return
            if p.pts is None:
                return
            shift = round(Fraction(self._offset_s) / Fraction(p.time_base))
            p.pts += shift
            if p.dts is not None:
                p.dts += shift
            p.stream = self._stream
            yield p
            return
        frame = next(self._source, None)
        frames = self._resampler.resample(frame) if frame is not None else self._resampler.resample(None)
        for f in frames:
            f.pts = self._written + round(self._offset_s * self._rate)
            f.time_base = Fraction(1, self._rate)
            self._written += f.samples
            yield from self._stream.encode(f)
        if frame is None:
            yield from self._stream.encode(None)
            self._done = True

    def feed_until(self, seconds: float | None) -> None:
        """Mux audio whose start time is before ``seconds`` (None: all that is left)."""
        while True:
            if self._pending is not None:
                p = self._pending
                if seconds is not None and p.pts is not None and float(p.pts * p.time_base) >= seconds:
                    return
                self._pending = None
                self._out.mux(p)
                continue
            if self._done:
                return
            batch = list(self._next_packets())
            for p in batch[:-1]:
                self._out.mux(p)
            if batch:
                self._pending = batch[-1]

    def close(self) -> None:
        self._in.close()


def assemble(runs: Sequence[Run], output: str | os.PathLike, *, codec: str, fps: Fraction | int,
             size: tuple[int, int], audio: str | os.PathLike | None = None, audio_offset_s: float = 0.0,
             timecode: str | None = None, reference: str | os.PathLike | None = None, overwrite: bool = False,
             progress: Progress | None = None) -> AssembleResult:
    """Write ``runs`` one after the other into ``output``, copying packets where it can.

    Parameters
    ----------
    runs : sequence of Run
        Consecutive output ranges from 0 on (checked); a source is a video file
        or a PNG sequence folder (``frame_000000.png`` ..., always encoded).
    output : path-like
        A ``.mov`` (ProRes, DNxHR) or ``.mp4`` (H.264) file.
    codec : {"mp4", "prores_hq", "dnxhr_hqx"}
    fps : Fraction or int
        Rate of the output (and of every source's timeline).
    size : (width, height)
        Frame size of the output (every source's frames have it).
    audio : path-like, optional
        A file whose first audio track is muxed whole (copied or encoded, see the module's text).
    audio_offset_s : float
        Where the audio's first sample sits on the output's timeline.
    timecode : str, optional
        Start timecode (``"01:00:00:00"``), written as a ``tmcd`` track.
    reference : path-like, optional
        The file whose colour description the output keeps when it is in the
        delivery codec (the picture; see :func:`plan_runs`).
    overwrite : bool
        Whether an existing ``output`` may be replaced.
    progress : Progress, optional
        Updated once per frame; cancelling leaves no output.

    Returns
    -------
    AssembleResult

    Raises
    ------
    MediaError
        If a source cannot be read, a run does not fit it, or the output cannot be written.
    """
    progress = progress or null_progress()
    spec = codec_spec(codec)
    fps = Fraction(fps)
    runs = list(runs)
    end = 0
    for r in runs:
        if r.start != end or r.stop <= r.start:
            raise MediaError(f"the runs must follow each other from frame 0; {r.label or 'a run'} starts at {r.start}")
        end = r.stop
    w, h = int(size[0]), int(size[1])
    if w < spec.min_size[0] or h < spec.min_size[1]:
        raise MediaError(f"{spec.name} needs frames of at least {spec.min_size[0]}x{spec.min_size[1]}; "
                         f"the picture is {w}x{h}: deliver it as {', '.join(c for c in CODECS if c != spec.name)}")
    coded = (w + w % 2, h + h % 2)
    plan, colour = plan_runs(runs, spec, fps=fps, size=coded, reference=None if reference is None else Path(reference))
    output = Path(output)
    sources: dict[Path, _CopySource] = {}
    track = None
    try:
        with atomic_path(output, suffix=output.suffix or f".{spec.muxer}", replace=overwrite) as tmp:
            options = {"movflags": "+faststart"} if spec.muxer == "mp4" else {}
            with av.open(str(tmp), "w", format=spec.muxer, container_options=options) as out:
                if timecode:
                    out.metadata["timecode"] = timecode
                vs = out.add_stream(spec.encoder, rate=fps)
                vs.width, vs.height, vs.pix_fmt = coded[0], coded[1], spec.pix_fmt
                vs.options = dict(spec.options)
                cc = vs.codec_context
                cc.colorspace, cc.color_primaries, cc.color_trc, cc.color_range = colour
                vs.time_base = 1 / fps
                if audio is not None:
                    track = _Audio(Path(audio), out, spec.muxer, audio_offset_s)
                tb = 1 / fps
                last_dts = None
                done = 0

                def mux(packet: av.Packet, pts: int, dts: int) -> None:
                    nonlocal last_dts
                    if last_dts is not None and dts <= last_dts:
                        dts = last_dts + 1
                    if dts > pts:
                        raise MediaError(f"cannot join the runs of {output.name}: decode times overrun")
                    last_dts = dts
                    packet.stream = vs
                    packet.time_base = tb
                    packet.pts, packet.dts, packet.duration = pts, dts, 1
                    if track is not None:
                        track.feed_until(float((pts + 1) * tb))
                    out.mux(packet)

                for item in plan:
                    r = item.run
                    if item.mode == "copy":
                        src = sources.get(r.source)
                        if src is None:
                            src = sources[r.source] = _CopySource(r.source, fps)
                        for k, dk, packet in src.packets(r.offset, r.offset + r.frames):
                            mux(packet, r.start + k - r.offset, r.start + dk - r.offset)
                            done += 1
                            progress.update(done, end)
                    else:
                        enc = _new_encoder(spec, coded, fps, colour)   # a run of its own: it starts on a keyframe
                        for t, rgb in _iter_source(r.source, r.offset, r.offset + r.frames, fps):
                            frame = _to_frame(rgb, spec.pix_fmt, coded, colour)
                            frame.pts, frame.time_base = t - r.offset, tb
                            for packet in enc.encode(frame):
                                mux(packet, r.start + packet.pts, r.start + packet.dts)
                            done += 1
                            progress.update(done, end)
                        for packet in enc.encode(None):
                            mux(packet, r.start + packet.pts, r.start + packet.dts)
                if track is not None:
                    track.feed_until(None)
    except av.FFmpegError as exc:
        raise MediaError(f"cannot write {output}: {exc.strerror or exc}") from None
    except OSError as exc:
        raise MediaError(f"cannot write {output}: {exc.strerror or exc}") from None
    finally:
        for s in sources.values():
            s.close()
        if track is not None:
            track.close()
    progress.update(1.0)
    return AssembleResult(output, end, tuple(plan), track.description if track is not None else "none", timecode)
