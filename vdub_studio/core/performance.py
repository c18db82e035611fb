"""A captured facial performance: the data contract between capture and synthesis.

A :class:`FaceTrack` holds, per frame of one clip, what the face tracker saw
and what the capture stage derived from it. Arrays are read-only after
construction so that threads may share them.

Coordinate conventions
----------------------
- ``landmarks`` are in *pixels* of the decoded frame: x to the right, y down,
  z is MediaPipe's relative depth scaled by the frame width (so x, y and z share
  a unit; smaller z is nearer the camera).
- ``canonical`` holds the first 468 landmarks mapped into the canonical face
  frame of the FaceLandmarker bundle (centimetres, y up) by a per-frame
  similarity transform. The inverse of that transform is the *pose*:
  ``landmarks[:, :468] ~= scale * canonical @ rotation.T + translation``
  (a scaled-orthographic camera in pixel units).
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from vdub_studio.core.arrays import readonly

#: The 52 blendshape names of the FaceLandmarker bundle, in its output order.
ARKIT_NAMES: tuple[str, ...] = (
    "_neutral",
    "browDownLeft", "browDownRight", "browInnerUp", "browOuterUpLeft", "browOuterUpRight",
    "cheekPuff", "cheekSquintLeft", "cheekSquintRight",
    "eyeBlinkLeft", "eyeBlinkRight", "eyeLookDownLeft", "eyeLookDownRight",
    "eyeLookInLeft", "eyeLookInRight", "eyeLookOutLeft", "eyeLookOutRight",
    "eyeLookUpLeft", "eyeLookUpRight", "eyeSquintLeft", "eyeSquintRight",
    "eyeWideLeft", "eyeWideRight",
    "jawForward", "jawLeft", "jawOpen", "jawRight",
    "mouthClose", "mouthDimpleLeft", "mouthDimpleRight", "mouthFrownLeft", "mouthFrownRight",
    "mouthFunnel", "mouthLeft", "mouthLowerDownLeft", "mouthLowerDownRight",
    "mouthPressLeft", "mouthPressRight", "mouthPucker", "mouthRight",
    "mouthRollLower", "mouthRollUpper", "mouthShrugLower", "mouthShrugUpper",
    "mouthSmileLeft", "mouthSmileRight", "mouthStretchLeft", "mouthStretchRight",
    "mouthUpperUpLeft", "mouthUpperUpRight",
    "noseSneerLeft", "noseSneerRight",
)

#: The mouth set M of docs/method.md section 2 (jaw, mouth and cheek shapes).
MOUTH_NAMES: tuple[str, ...] = tuple(
    n for n in ARKIT_NAMES if n.startswith(("jaw", "mouth")) or n == "cheekPuff"
)

FORMAT_VERSION = 1


def head_angles(rotation: np.ndarray) -> np.ndarray:
    """Yaw, pitch and roll, in radians, of per-frame pose rotations (``FaceTrack.rotation``).

    The one definition of the head's turn (the real-footage limits of
    ``pipeline/footage.py`` and the Live Link export read it). Yaw and pitch
    are the direction the face looks in: the angle of its forward axis
    (canonical +z) from the camera's axis, horizontally and vertically; roll
    is the angle of its up axis (canonical +y) in the image.

    Parameters
    ----------
    rotation : ndarray, shape (f, 3, 3)
        Canonical-to-pixel rotations (a frontal face is about ``diag(1, -1, -1)``:
        the pixel frame has y down).

    Returns
    -------
    ndarray, shape (f, 3)
        Yaw > 0 when the face turns towards the image's right, pitch > 0 when it
        looks down, roll > 0 when it tilts counter-clockwise in the image; NaN
        where the rotation is NaN. Exact for a turn about one axis.

    Examples
    --------
    >>> c, s = np.cos(0.3), np.sin(0.3)
    >>> turned = np.diag([1.0, -1.0, -1.0]) @ np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    >>> (np.round(head_angles(turned[None])[0], 6) + 0.0).tolist()
    [0.3, 0.0, 0.0]
    """
    r = np.asarray(rotation, np.float64)
    fwd, up = r[:, :, 2], r[:, :, 1]   # where the face's forward and up axes point, in pixels
    depth = np.abs(fwd[:, 2]) + 1e-9
    return np.stack([np.arctan2(fwd[:, 0], depth), np.arctan2(fwd[:, 1], depth),
                     np.arctan2(-up[:, 0], -up[:, 1])], axis=1)


@dataclass(frozen=True)
class FaceTrack:
    """Per-frame face capture of one clip.

    Parameters
    ----------
    fps : float
        Frame rate of the clip's (constant-rate) timeline.
    width, height : int
        Size of the decoded frames in pixels.
    landmarks : ndarray, shape (f, 478, 3), float32
        Landmarks in pixels (see module docstring), after temporal filtering
        and gap interpolation. Undefined (NaN) where ``valid`` is False.
    raw_landmarks : ndarray, shape (f, 478, 3), float32
        The tracker's landmarks before filtering (NaN where no face).
    blendshapes : ndarray, shape (f, 52), float32
        Blendshape weights in [0, 1], in :data:`ARKIT_NAMES` order.
    transforms : ndarray, shape (f, 4, 4), float32
        The tracker's facial transformation matrices (its own camera model).
    valid : ndarray, shape (f,), bool
        Frames whose face is usable (tracked, or interpolated across a short gap).
    interpolated : ndarray, shape (f,), bool
        Frames filled by interpolation across a short gap.
    confidence : ndarray, shape (f,), float32
        A per-frame confidence in [0, 1] (0 where no face).
    canonical : ndarray, shape (f, 468, 3), float32
        Landmarks in the canonical face frame.
    rotation : ndarray, shape (f, 3, 3), float32
    scale : ndarray, shape (f,), float32
    translation : ndarray, shape (f, 3), float32
        The pose mapping canonical to pixel coordinates.
    face_count : ndarray, shape (f,), int16
        How many faces the tracker saw in each frame.
    """

    fps: float
    width: int
    height: int
    landmarks: np.ndarray
    raw_landmarks: np.ndarray
    blendshapes: np.ndarray
    transforms: np.ndarray
    valid: np.ndarray
    interpolated: np.ndarray
    confidence: np.ndarray
    canonical: np.ndarray
    rotation: np.ndarray
    scale: np.ndarray
    translation: np.ndarray
    face_count: np.ndarray
    blendshape_names: tuple[str, ...] = field(default=ARKIT_NAMES)

    _DTYPES = {
        "landmarks": np.float32, "raw_landmarks": np.float32, "blendshapes": np.float32,
        "transforms": np.float32, "valid": np.bool_, "interpolated": np.bool_,
        "confidence": np.float32, "canonical": np.float32, "rotation": np.float32,
        "scale": np.float32, "translation": np.float32, "face_count": np.int16,
    }

    def __post_init__(self) -> None:
        f = len(self.valid)
        for name, dt in self._DTYPES.items():
            arr = readonly(getattr(self, name), dt)
            if arr.shape[:1] != (f,):
                raise ValueError(f"FaceTrack.{name} has {arr.shape[0]} frames, expected {f}")
            object.__setattr__(self, name, arr)
        if self.blendshapes.shape[1] != len(self.blendshape_names):
            raise ValueError("blendshapes and blendshape_names disagree in length")

    @property
    def n_frames(self) -> int:
        """Number of frames."""
        return int(self.valid.shape[0])

    @property
    def valid_fraction(self) -> float:
        """Fraction of frames with a usable face."""
        return float(self.valid.mean()) if self.n_frames else 0.0

    def weights(self, names: tuple[str, ...] | list[str]) -> np.ndarray:
        """Blendshape curves for ``names``, shape ``(f, len(names))``."""
        idx = [self.blendshape_names.index(n) for n in names]
        return self.blendshapes[:, idx]

    def save(self, path: str | Path, *, tag: str = "") -> None:
        """Write the track to an ``.npz`` file (atomically).

        ``tag`` names what the track belongs to (the project's role and capture
        key); :meth:`load` with another tag refuses the file.
        """
        from vdub_studio.core.atomic import atomic_path

        arrays = {f.name: getattr(self, f.name) for f in fields(self) if f.name in self._DTYPES}
        meta = np.array([self.fps, self.width, self.height, FORMAT_VERSION], dtype=np.float64)
        with atomic_path(Path(path)) as tmp:
            with open(tmp, "wb") as fh:
                np.savez(fh, _meta=meta, _names=np.array(self.blendshape_names), _tag=np.array(tag), **arrays)

    @classmethod
    def load(cls, path: str | Path, *, tag: str | None = None) -> "FaceTrack":
        """Read a track written by :meth:`save`.

        Raises
        ------
        OSError
            If the file cannot be read.
        ValueError
            If it is damaged (truncated, not an ``.npz`` of a track), of another format
            version, or (with ``tag``) belongs to something else.
        """
        try:
            with np.load(Path(path), allow_pickle=False) as z:
                meta = z["_meta"]
                if int(meta[3]) != FORMAT_VERSION:
                    raise ValueError(f"{path}: face track format {int(meta[3])}, expected {FORMAT_VERSION}")
                saved_tag = str(z["_tag"]) if "_tag" in z.files else ""
                if tag is not None and saved_tag != tag:
                    raise ValueError(f"{path} is the track of {saved_tag or 'another clip'}, not of {tag}")
                kw = {name: z[name] for name in cls._DTYPES}
                names = tuple(str(n) for n in z["_names"])
            return cls(fps=float(meta[0]), width=int(meta[1]), height=int(meta[2]), blendshape_names=names, **kw)
        except (ValueError, OSError):
            raise
        except Exception as exc:  # a truncated zip, a missing array, a wrong shape: the file is damaged
            raise ValueError(f"{path} is damaged ({type(exc).__name__}: {exc})") from None
