"""Synthetic faces and tracks for the synthesis tests (no test material needed)."""

from __future__ import annotations

import numpy as np
import pytest

from vdub_studio.core.performance import ARKIT_NAMES, MOUTH_NAMES, FaceTrack
from vdub_studio.synthesis.face_model import FaceModel
from vdub_studio.core.face_geometry import INNER_LOWER, INNER_UPPER, OUTER_LOWER, OUTER_UPPER

MOUTH_Y = -4.3
MOUTH_C = np.array([0.0, MOUTH_Y, 5.0])


def synthetic_rest(rng: np.random.Generator, gap: float = 0.3) -> np.ndarray:
    """A 468-vertex point set laid out like the canonical face: lips open by ``gap`` cm."""
    n = rng.uniform([-7.0, -10.0, 0.0], [7.0, 9.0, 6.0], size=(468, 3))
    for seq, dy, half in ((OUTER_UPPER, 0.6, 2.45), (OUTER_LOWER, -0.7, 2.45),
                          (INNER_UPPER, gap / 2, 2.15), (INNER_LOWER, -gap / 2, 2.15)):
        xs = np.linspace(-half, half, len(seq))
        for v, x in zip(seq, xs):
            n[v] = (x, MOUTH_Y + dy * (1 - (x / (half + 0.3)) ** 2), 5.0 - 0.2 * abs(x))
    for v, x in ((61, -2.45), (291, 2.45), (78, -2.15), (308, 2.15)):
        n[v] = (x, MOUTH_Y, 4.3)
    n[1] = (0.0, -1.1, 7.5)
    n[4] = (0.0, -0.46, 7.6)
    return n


def synthetic_shapes(rng: np.random.Generator, rest: np.ndarray, *, closer: bool = True) -> np.ndarray:
    """52 displacement fields: mouth shapes local to the mouth, the others around the eyes.

    ``jawOpen`` moves everything below the lip line down by up to 1 cm (opens the lips);
    ``mouthClose`` (if ``closer``) moves the lower lip up by 1 cm (closes them).
    """
    k = len(ARKIT_NAMES)
    B = np.zeros((k, 468, 3))
    d_mouth = np.linalg.norm(rest - MOUTH_C, axis=1)
    f_mouth = np.exp(-0.5 * (d_mouth / 1.5) ** 2)
    below = (rest[:, 1] < MOUTH_Y - 1e-9).astype(float)
    eyes = np.exp(-0.5 * (np.minimum(np.linalg.norm(rest[:, :2] - (-3, 3), axis=1),
                                     np.linalg.norm(rest[:, :2] - (3, 3), axis=1)) / 1.0) ** 2)
    for j, name in enumerate(ARKIT_NAMES):
        if name == "_neutral":
            continue
        if name in MOUTH_NAMES:
            vec = rng.normal(scale=0.15, size=3)
            vec[1] = 0.0  # keep the lip gap to the two named shapes below
            B[j] = f_mouth[:, None] * vec
        else:
            B[j] = eyes[:, None] * rng.normal(scale=0.3, size=3)
    jo = ARKIT_NAMES.index("jawOpen")
    B[jo, :, 1] -= np.exp(-0.5 * (d_mouth / 3.0) ** 2) * below
    mc = ARKIT_NAMES.index("mouthClose")
    if closer:
        B[mc, :, 1] += f_mouth * below / f_mouth[list(INNER_LOWER[1:-1])].mean()
    return B


def make_track(canonical: np.ndarray, blendshapes: np.ndarray, valid: np.ndarray | None = None,
               fps: float = 25.0) -> FaceTrack:
    f = len(canonical)
    valid = np.ones(f, bool) if valid is None else valid
    lm = np.zeros((f, 478, 3), np.float32)
    lm[:, :468] = canonical
    return FaceTrack(
        fps=fps, width=360, height=288, landmarks=lm, raw_landmarks=lm, blendshapes=blendshapes,
        transforms=np.tile(np.eye(4, dtype=np.float32), (f, 1, 1)), valid=valid,
        interpolated=np.zeros(f, bool), confidence=valid.astype(np.float32), canonical=canonical,
        rotation=np.tile(np.eye(3, dtype=np.float32), (f, 1, 1)), scale=np.ones(f, np.float32),
        translation=np.zeros((f, 3), np.float32), face_count=valid.astype(np.int16),
    )


def random_weights(rng: np.random.Generator, f: int) -> np.ndarray:
    """Smooth-ish weights in [0, 1]; ``_neutral`` nearly constant as MediaPipe's is."""
    raw = rng.uniform(0.0, 1.0, size=(f, len(ARKIT_NAMES)))
    kernel = np.ones(3) / 3
    sm = np.apply_along_axis(lambda c: np.convolve(c, kernel, mode="same"), 0, raw)
    sm[:, 0] = 1e-5
    return np.clip(sm, 0.0, 1.0)


def model_from(rest: np.ndarray, shapes: np.ndarray) -> FaceModel:
    return FaceModel(neutral=rest, shapes=shapes, names=ARKIT_NAMES, support=np.ones(len(ARKIT_NAMES)),
                     dropped=(), r2_lips=1.0, r2_all=1.0, ridge=0.0, n_frames=0)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(1234)


@pytest.fixture
def synth():
    """The helpers above, as a namespace."""
    class _S:
        rest = staticmethod(synthetic_rest)
        shapes = staticmethod(synthetic_shapes)
        track = staticmethod(make_track)
        weights = staticmethod(random_weights)
        model = staticmethod(model_from)
    return _S
