"""Small inputs for the speech tests: synthetic audio, face tracks and alignments."""

from __future__ import annotations

import shutil
import subprocess
import wave
from pathlib import Path

import numpy as np
import pytest

from vdub_studio.core.face_geometry import GAP_PAIRS, MOUTH_CORNERS
from vdub_studio.core.performance import ARKIT_NAMES, FaceTrack


def make_track(gaps: np.ndarray, *, fps: float = 25.0, width=5.0, valid=None) -> FaceTrack:
    """A FaceTrack whose inner-lip gap (cm) follows ``gaps``, mouth width ``width`` cm
    (a scalar or one value per frame)."""
    gaps = np.asarray(gaps, dtype=np.float32)
    f = gaps.size
    width = np.broadcast_to(np.asarray(width, dtype=np.float32), (f,))
    rng = np.random.default_rng(0)
    base = rng.normal(0.0, 3.0, size=(468, 3)).astype(np.float32)
    canonical = np.repeat(base[None], f, axis=0)
    left, right = MOUTH_CORNERS
    canonical[:, left] = np.stack([-width / 2, np.zeros(f), np.zeros(f)], axis=1)
    canonical[:, right] = np.stack([width / 2, np.zeros(f), np.zeros(f)], axis=1)
    for k, (up, lo) in enumerate(GAP_PAIRS):
        x = (k - 2) * width / 6
        canonical[:, up] = np.stack([x, gaps / 2, np.zeros(f)], axis=1)
        canonical[:, lo] = np.stack([x, -gaps / 2, np.zeros(f)], axis=1)
    valid = np.ones(f, bool) if valid is None else np.asarray(valid, bool)
    lm = np.zeros((f, 478, 3), np.float32)
    lm[:, :468] = canonical * 10 + 100
    return FaceTrack(
        fps=fps, width=360, height=288, landmarks=lm, raw_landmarks=lm,
        blendshapes=np.zeros((f, len(ARKIT_NAMES)), np.float32),
        transforms=np.tile(np.eye(4, dtype=np.float32), (f, 1, 1)), valid=valid,
        interpolated=np.zeros(f, bool), confidence=valid.astype(np.float32), canonical=canonical,
        rotation=np.tile(np.eye(3, dtype=np.float32), (f, 1, 1)), scale=np.full(f, 10, np.float32),
        translation=np.full((f, 3), 100, np.float32), face_count=valid.astype(np.int16),
    )


def read_wav(path: Path) -> tuple[np.ndarray, int]:
    with wave.open(str(path)) as w:
        rate = w.getframerate()
        x = np.frombuffer(w.readframes(w.getnframes()), dtype="<i2").astype(np.float32) / 32768.0
        if w.getnchannels() > 1:
            x = x.reshape(-1, w.getnchannels()).mean(axis=1)
    return x, rate


@pytest.fixture(scope="session")
def espeak_speech(tmp_path_factory):
    """A factory: synthetic speech of a sentence (espeak-ng) with 0.3 s of digital
    silence on each side, as (samples, rate)."""
    exe = shutil.which("espeak-ng")
    if exe is None:
        pytest.skip("espeak-ng is not installed")
    out_dir = tmp_path_factory.mktemp("espeak")

    def make(text: str) -> tuple[np.ndarray, int]:
        path = out_dir / f"{abs(hash(text))}.wav"
        subprocess.run([exe, "-v", "en-us", "-s", "140", "-w", str(path), text], check=True)
        x, rate = read_wav(path)
        pad = np.zeros(int(0.3 * rate), np.float32)
        return np.concatenate([pad, x, pad]), rate

    return make
