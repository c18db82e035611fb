"""Data exports of a dub: the curves as CSV, and in the Live Link Face CSV layout.

``curves CSV``
    One row per target frame: ``frame``, ``time_s``, the 52 final blendshape
    weights (after transfer, edits and enforcement) under their ARKit names,
    then ``raw:<name>`` (the dubber, mapped onto the target timeline) and
    ``transferred:<name>`` for the mouth set, the enforcement flag and inner-lip
    gap, the retrieved target frame ``i(t)`` and the three energy terms.
``Live Link Face CSV``
    The layout the Live Link Face app records (``Timecode``,
    ``BlendShapeCount``, the 52 ARKit shapes capitalised in ARKit order plus
    ``TongueOut``, then head and eye rotations in radians), so the performance
    can drive a rig in Unreal, Maya or Blender. Head rotation comes from the
    target's tracked pose (:func:`vdub_studio.core.performance.head_angles`:
    yaw > 0 towards the image's right, pitch > 0 looking down, roll > 0
    counter-clockwise in the image); the eyes are not tracked and stay 0.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from vdub_studio.core.atomic import atomic_path
from vdub_studio.core.performance import MOUTH_NAMES, head_angles
from vdub_studio.core.timecode import frame_to_timecode

#: ARKit's blendshape order (ARFaceAnchor.BlendShapeLocation), as Live Link Face writes it.
LIVELINK_SHAPES: tuple[str, ...] = (
    "eyeBlinkLeft", "eyeLookDownLeft", "eyeLookInLeft", "eyeLookOutLeft", "eyeLookUpLeft", "eyeSquintLeft",
    "eyeWideLeft", "eyeBlinkRight", "eyeLookDownRight", "eyeLookInRight", "eyeLookOutRight", "eyeLookUpRight",
    "eyeSquintRight", "eyeWideRight", "jawForward", "jawLeft", "jawRight", "jawOpen", "mouthClose",
    "mouthFunnel", "mouthPucker", "mouthLeft", "mouthRight", "mouthSmileLeft", "mouthSmileRight",
    "mouthFrownLeft", "mouthFrownRight", "mouthDimpleLeft", "mouthDimpleRight", "mouthStretchLeft",
    "mouthStretchRight", "mouthRollLower", "mouthRollUpper", "mouthShrugLower", "mouthShrugUpper",
    "mouthPressLeft", "mouthPressRight", "mouthLowerDownLeft", "mouthLowerDownRight", "mouthUpperUpLeft",
    "mouthUpperUpRight", "browDownLeft", "browDownRight", "browInnerUp", "browOuterUpLeft", "browOuterUpRight",
    "cheekPuff", "cheekSquintLeft", "cheekSquintRight", "noseSneerLeft", "noseSneerRight", "tongueOut",
)
LIVELINK_ROTATIONS = ("HeadYaw", "HeadPitch", "HeadRoll", "LeftEyeYaw", "LeftEyePitch", "LeftEyeRoll",
                      "RightEyeYaw", "RightEyePitch", "RightEyeRoll")


def timecode(frame: int, fps: float) -> str:
    """SMPTE-like ``HH:MM:SS:FF.mmm`` of a frame, as Live Link Face writes it.

    Examples
    --------
    >>> timecode(0, 25.0)
    '00:00:00:00.000'
    >>> timecode(1501, 25.0)
    '00:01:00:01.000'
    """
    return frame_to_timecode(int(frame), fps, drop_frame=False) + ".000"


def write_curves_csv(path: str | Path, motion, *, fps: float, names: tuple[str, ...]) -> Path:
    """Write the curves of a motion result as CSV (see the module docstring)."""
    final = np.asarray(motion.enforcement.beta)
    raw = np.asarray(motion.transfer.raw)
    transferred = np.asarray(motion.transfer.final)
    mouth = [n for n in MOUTH_NAMES if n in names]
    mi = [names.index(n) for n in mouth]
    r = motion.retrieval
    header = (["frame", "time_s"] + list(names) + [f"raw:{n}" for n in mouth] + [f"transferred:{n}" for n in mouth]
              + ["enforced", "inner_lip_gap", "retrieved_frame", "d_b", "d_m", "d_f"])
    path = Path(path)
    with atomic_path(path, suffix=".csv") as tmp:
        with open(tmp, "w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh)
            w.writerow(header)
            for t in range(final.shape[0]):
                w.writerow([t, f"{t / fps:.4f}"] + [f"{v:.5f}" for v in final[t]]
                           + [f"{v:.5f}" for v in raw[t, mi]] + [f"{v:.5f}" for v in transferred[t, mi]]
                           + [int(motion.enforcement.enforced[t]), f"{motion.enforcement.gap[t]:.5f}",
                              int(r.indices[t]), f"{r.d_b[t]:.4f}", f"{r.d_m[t]:.4f}", f"{r.d_f[t]:.4f}"])
    return path


def write_livelink_csv(path: str | Path, motion, track, *, fps: float, names: tuple[str, ...]) -> Path:
    """Write the final curves in the Live Link Face CSV layout (see the module docstring)."""
    final = np.asarray(motion.enforcement.beta)
    cols = [names.index(n) if n in names else -1 for n in LIVELINK_SHAPES]
    angles = head_angles(track.rotation)
    header = ["Timecode", "BlendShapeCount"] + [n[0].upper() + n[1:] for n in LIVELINK_SHAPES] + list(LIVELINK_ROTATIONS)
    count = len(LIVELINK_SHAPES) + len(LIVELINK_ROTATIONS)
    path = Path(path)
    with atomic_path(path, suffix=".csv") as tmp:
        with open(tmp, "w", newline="", encoding="utf-8") as fh:
            w = csv.writer(fh)
            w.writerow(header)
            for t in range(final.shape[0]):
                shapes = [final[t, c] if c >= 0 and np.isfinite(final[t, c]) else 0.0 for c in cols]
                ang = angles[t] if np.all(np.isfinite(angles[t])) else np.zeros(3)
                w.writerow([timecode(t, fps), count] + [f"{v:.6f}" for v in shapes]
                           + [f"{v:.6f}" for v in ang] + ["0.000000"] * 6)
    return path
