"""Small clips made at test time with PyAV (and the ffmpeg CLI where that is simplest)."""

from __future__ import annotations

import json
import shutil
import subprocess
from fractions import Fraction
from pathlib import Path

import av
import numpy as np
import pytest


def gradient(width: int, height: int, t: int = 0) -> np.ndarray:
    """A smooth RGB pattern that differs along x, along y and over time."""
    x = np.linspace(0, 1, width)[None, :]
    y = np.linspace(0, 1, height)[:, None]
    r = 30 + 190 * x + 0 * y
    g = 30 + 190 * y + 0 * x
    b = np.full((height, width), 40 + 6 * (t % 30), np.float64)
    return np.stack([r, g, b], axis=-1).round().astype(np.uint8)


def level(k: int) -> int:
    """Grey level that identifies source frame ``k`` (robust to lossy coding)."""
    return 16 + 10 * k


def write_clip(
    path: Path,
    *,
    width: int = 64,
    height: int = 48,
    pts_ms: list[int] | None = None,
    n: int = 10,
    fps: int = 25,
    frame_fn=None,
    audio: tuple[int, int, float] | None = None,
    audio_tracks: int = 1,
    codec: str = "libx264",
    rotation: int | None = None,
    crf: int = 12,
    gop: int | None = None,
    preset: str = "ultrafast",
    audio_offset: float = 0.0,
) -> Path:
    """Encode a clip with PyAV.

    ``pts_ms`` gives frame timestamps in milliseconds (a variable frame rate); otherwise
    ``n`` frames at ``fps``. ``audio = (rate, channels, seconds)`` adds a 440 Hz tone
    (a 660 Hz one on a second track), starting ``audio_offset`` seconds after the video.
    """
    frame_fn = frame_fn or (lambda k: gradient(width, height, k))
    with av.open(str(path), "w") as c:
        vs = c.add_stream(codec, rate=fps)
        vs.width, vs.height, vs.pix_fmt = width, height, "yuv420p"
        if codec == "libx264":
            vs.options = {"crf": str(crf), "preset": preset}
        if gop is not None:
            vs.codec_context.gop_size = gop
        tb = Fraction(1, 1000) if pts_ms is not None else Fraction(1, fps)
        vs.codec_context.time_base = tb
        vs.time_base = tb
        if rotation is not None:
            vs.set_display_rotation(rotation)
        streams = []
        if audio:
            rate, ch, _ = audio
            for _ in range(audio_tracks):
                a = c.add_stream("aac", rate=rate)
                a.layout = "mono" if ch == 1 else "stereo"
                streams.append(a)
        stamps = pts_ms if pts_ms is not None else list(range(n))
        for k, ts in enumerate(stamps):
            frame = av.VideoFrame.from_ndarray(frame_fn(k), format="rgb24")
            frame.pts, frame.time_base = ts, tb
            for p in vs.encode(frame):
                c.mux(p)
        for p in vs.encode():
            c.mux(p)
        for j, a in enumerate(streams):
            rate, ch, seconds = audio
            t = np.arange(int(rate * seconds)) / rate
            tone = (0.5 * np.sin(2 * np.pi * (440 + 220 * j) * t)).astype(np.float32)
            data = np.repeat(tone[None, :], ch, axis=0)
            frame = av.AudioFrame.from_ndarray(np.ascontiguousarray(data), format="fltp", layout=a.layout.name)
            frame.sample_rate, frame.pts = rate, round(audio_offset * rate)
            frame.time_base = Fraction(1, rate)
            for p in a.encode(frame):
                c.mux(p)
            for p in a.encode():
                c.mux(p)
    return path


def ffprobe(path: Path) -> dict:
    """ffprobe's view of the streams (and the first audio packet) of a file."""
    out = subprocess.run(
        ["ffprobe", "-v", "error", "-show_streams", "-show_format", "-of", "json", str(path)],
        check=True, capture_output=True, text=True,
    ).stdout
    info = json.loads(out)
    first = subprocess.run(
        ["ffprobe", "-v", "error", "-select_streams", "a:0", "-show_entries", "packet=pts_time",
         "-read_intervals", "%+#1", "-of", "json", str(path)],
        check=True, capture_output=True, text=True,
    ).stdout
    info["first_audio_packet"] = json.loads(first).get("packets", [])
    return info


@pytest.fixture(scope="session")
def need_ffmpeg():
    if shutil.which("ffmpeg") is None or shutil.which("ffprobe") is None:
        pytest.skip("ffmpeg CLI not installed")


@pytest.fixture(scope="session")
def clips(tmp_path_factory) -> dict[str, Path]:
    """The shared small clips (made once per session)."""
    d = tmp_path_factory.mktemp("clips")
    vfr_pts = [0, 40, 80, 120, 160, 200, 220, 240, 260, 280, 320, 360, 440, 520, 560, 600, 640, 680, 720, 760]
    out = {
        "odd": write_clip(d / "odd.mp4", width=360, height=288, n=12, audio=(44100, 2, 0.48)),
        "vfr": write_clip(d / "vfr.mp4", width=64, height=48, pts_ms=vfr_pts,
                          frame_fn=lambda k: np.full((48, 64, 3), level(k), np.uint8)),
        "silent": write_clip(d / "silent.mp4", width=64, height=48, n=10),
        "tone": write_clip(d / "tone.mp4", width=64, height=48, n=25, audio=(16000, 1, 1.0), audio_tracks=2),
        "rotated": write_clip(d / "rotated.mp4", width=64, height=48, n=3, rotation=90,
                              frame_fn=lambda k: _quadrants(64, 48)),
        "long": write_clip(d / "long.mp4", width=64, height=48, n=80, audio=(48000, 2, 3.2),
                           frame_fn=lambda k: np.full((48, 64, 3), 8 + 3 * k, np.uint8)),
    }
    (d / "notes.txt").write_text("this is not a video\n" * 50)
    out["text"] = d / "notes.txt"
    (d / "noise.mp4").write_bytes(np.random.default_rng(0).integers(0, 256, 4096, dtype=np.uint8).tobytes())
    out["noise"] = d / "noise.mp4"
    out["vfr_pts"] = vfr_pts
    return out


def _quadrants(width: int, height: int) -> np.ndarray:
    img = np.zeros((height, width, 3), np.uint8)
    img[: height // 2, : width // 2] = (255, 0, 0)
    img[: height // 2, width // 2 :] = (0, 255, 0)
    img[height // 2 :, : width // 2] = (0, 0, 255)
    img[height // 2 :, width // 2 :] = (255, 255, 255)
    return img


def write_wav(path: Path, samples: np.ndarray, rate: int) -> Path:
    """A PCM s16le WAV of float samples ``(n,)`` or ``(n, ch)``."""
    data = np.asarray(samples, np.float32).reshape(len(samples), -1)
    layout = "mono" if data.shape[1] == 1 else "stereo"
    with av.open(str(path), "w", format="wav") as c:
        a = c.add_stream("pcm_s16le", rate=rate)
        a.layout = layout
        frame = av.AudioFrame.from_ndarray(
            np.round(np.clip(data, -1, 1) * 32767).astype(np.int16).reshape(1, -1), format="s16", layout=layout
        )
        frame.sample_rate, frame.pts = rate, 0
        for p in a.encode(frame):
            c.mux(p)
        for p in a.encode():
            c.mux(p)
    return path
