"""OpenEXR images for VFX hand-off: half-float, scene-linear RGB, the source's primaries and timecode in the header.

An EXR holds linear light by convention (compositing adds and scales light);
video samples carry the camera's transfer curve. Each frame is therefore
converted from the decoder's YUV to RGB at 16 bits with the source's own matrix
and range (as the 16-bit PNG sequence is), then *linearised* by the inverse of
the source's transfer function, and stored as half floats (16-bit, 11-bit
mantissa: finer than a 10-bit source's steps over the whole range). The
``chromaticities`` attribute states the source's primaries (absent when the
source does not state them: OpenEXR then means BT.709, the assumption we make);
``framesPerSecond`` and each frame's SMPTE ``timeCode`` are written when known.

Which transfer is undone (FFmpeg's ``AVColorTransferCharacteristic``):

- BT.709 / BT.601 / BT.2020 (1, 6, 14, 15) and *unspecified* (2, read as BT.709,
  the HD convention every player follows): the inverse of the BT.709 camera
  curve (``V = 1.099 L^0.45 - 0.099``, linear below 0.018), the "rec709" of
  compositing packages;
- sRGB (13): the inverse sRGB curve; gamma 2.2 / 2.8 (4, 5): the power;
  linear (8): kept.
- PQ and HLG (16, 18) and any other curve are refused (:func:`check_transfer`):
  their linear light is display- or scene-referred in ways a hand-off must not
  guess.

The library is the Academy Software Foundation's ``OpenEXR`` binding (FFmpeg's
own ``exr`` encoder writes no chromaticities, rate or timecode).
"""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path

import numpy as np
import OpenEXR

from vdub_studio.core.errors import MediaError

__all__ = ["EXR_TRANSFERS", "check_transfer", "linearise", "delinearise", "chromaticities", "write_exr",
           "read_exr"]

#: Transfer characteristics a frame can be linearised from, by FFmpeg's number.
EXR_TRANSFERS = {1: "bt709", 2: "bt709", 6: "bt709", 14: "bt709", 15: "bt709", 13: "srgb", 4: "gamma22",
                 5: "gamma28", 8: "linear"}

#: CIE xy of red, green, blue and white by FFmpeg's ``AVColorPrimaries`` (those with D65 white).
_D65 = (0.3127, 0.3290)
_PRIMARIES = {1: (0.64, 0.33, 0.30, 0.60, 0.15, 0.06, *_D65),          # BT.709
              5: (0.64, 0.33, 0.29, 0.60, 0.15, 0.06, *_D65),          # BT.470 BG (625-line BT.601)
              6: (0.630, 0.340, 0.310, 0.595, 0.155, 0.070, *_D65),    # SMPTE 170M (525-line BT.601)
              7: (0.630, 0.340, 0.310, 0.595, 0.155, 0.070, *_D65),    # SMPTE 240M
              9: (0.708, 0.292, 0.170, 0.797, 0.131, 0.046, *_D65)}    # BT.2020


def check_transfer(transfer: int) -> str:
    """The curve :func:`linearise` undoes for FFmpeg transfer number ``transfer``.

    Raises
    ------
    MediaError
        For a transfer the export cannot linearise (PQ, HLG, ...), in one sentence.

    Examples
    --------
    >>> check_transfer(1), check_transfer(2)
    ('bt709', 'bt709')
    """
    curve = EXR_TRANSFERS.get(int(transfer))
    if curve is None:
        raise MediaError(f"cannot write an OpenEXR sequence of this source: its transfer curve (FFmpeg number "
                         f"{int(transfer)}, e.g. PQ or HLG) has no agreed linear light; export png16 or prores4444")
    return curve


def linearise(rgb: np.ndarray, curve: str) -> np.ndarray:
    """Linear light of non-linear RGB in [0, 1] (float32), undoing ``curve`` (:data:`EXR_TRANSFERS`).

    Examples
    --------
    >>> import numpy as np
    >>> [round(float(v), 3) for v in linearise(np.array([0.0, 0.081, 1.0], np.float32), "bt709")]
    [0.0, 0.018, 1.0]
    """
    v = np.asarray(rgb, np.float32)
    if curve == "bt709":
        return np.where(v < 0.081, v / 4.5, ((v + 0.099) / 1.099) ** (1 / 0.45)).astype(np.float32)
    if curve == "srgb":
        return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4).astype(np.float32)
    if curve == "gamma22":
        return v ** np.float32(2.2)
    if curve == "gamma28":
        return v ** np.float32(2.8)
    if curve == "linear":
        return v
    raise ValueError(f"unknown transfer curve {curve!r}")


def delinearise(lin: np.ndarray, curve: str) -> np.ndarray:
    """The inverse of :func:`linearise`: non-linear RGB of linear light (float64, for checks and readers).

    Examples
    --------
    >>> import numpy as np
    >>> round(float(delinearise(linearise(np.float32(0.5), "bt709"), "bt709")), 6)
    0.5
    """
    L = np.clip(np.asarray(lin, np.float64), 0.0, None)
    if curve == "bt709":
        return np.where(L < 0.018, 4.5 * L, 1.099 * L ** 0.45 - 0.099)
    if curve == "srgb":
        return np.where(L <= 0.0031308, 12.92 * L, 1.055 * L ** (1 / 2.4) - 0.055)
    if curve == "gamma22":
        return L ** (1 / 2.2)
    if curve == "gamma28":
        return L ** (1 / 2.8)
    if curve == "linear":
        return L
    raise ValueError(f"unknown transfer curve {curve!r}")


def chromaticities(primaries: int) -> tuple[float, ...] | None:
    """The EXR ``chromaticities`` of FFmpeg primaries number ``primaries``; None when unstated or unknown.

    Examples
    --------
    >>> chromaticities(1)[:2], chromaticities(2)
    ((0.64, 0.33), None)
    """
    return _PRIMARIES.get(int(primaries))


def write_exr(path: Path, rgb16: np.ndarray, *, curve: str, primaries: int = 2, fps: Fraction | None = None,
              timecode: tuple[int, int, int, int, bool] | None = None) -> None:
    """Write one frame: 16-bit non-linear RGB, linearised by ``curve``, as a half-float ZIP-compressed EXR.

    Parameters
    ----------
    path : Path
    rgb16 : ndarray, shape (h, w, 3), uint16
        Full 16-bit scale (``rgb48``), as converted with the source's matrix and range.
    curve : str
        :func:`check_transfer` of the source.
    primaries : int
        The source's primaries (FFmpeg's number); unstated ones write no ``chromaticities``.
    fps : Fraction, optional
        Written as ``framesPerSecond``.
    timecode : (hours, minutes, seconds, frames, drop_frame), optional
        Written as ``timeCode``.
    """
    lin = linearise(np.asarray(rgb16, np.float32) * np.float32(1.0 / 65535.0), curve)
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    chroma = chromaticities(primaries)
    if chroma is not None:
        header["chromaticities"] = chroma
    if fps is not None:
        header["framesPerSecond"] = Fraction(fps)
    if timecode is not None:
        tc = OpenEXR.TimeCode()
        tc.hours, tc.minutes, tc.seconds, tc.frame = (int(v) for v in timecode[:4])
        tc.dropFrame = bool(timecode[4])
        header["timeCode"] = tc
    OpenEXR.File(header, {"RGB": np.ascontiguousarray(lin.astype(np.float16))}).write(str(path))


def read_exr(path: Path) -> tuple[np.ndarray, dict]:
    """``(RGB float32 (h, w, 3), header)`` of an EXR :func:`write_exr` wrote (for checks and tools)."""
    f = OpenEXR.File(str(path))
    header = dict(f.header())
    return np.asarray(f.channels()["RGB"].pixels, np.float32), header
