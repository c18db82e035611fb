"""Key-framed curve overrides: the editor's hand-drawn replacement of one blendshape curve.

Part of the saved document (``core/document.py``, the ``curve_overrides`` of
``project.json``) and read by the weight transfer
(:func:`vdub_studio.synthesis.transfer.transfer_weights`), so it lives here, below both.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

#: How an override runs between its keys.
INTERPOLATIONS = ("linear", "hold")


@dataclass(frozen=True)
class CurveOverride:
    """Key-framed replacement of one curve between its first and last key.

    Parameters
    ----------
    name : str
        Blendshape name.
    keys : tuple of (int, float)
        ``(target frame, value)`` pairs; sorted by frame on construction. Values
        in [0, 1].
    interpolation : {"linear", "hold"}
        Linear interpolation between keys, or hold each key's value until the next.

    Examples
    --------
    >>> o = CurveOverride("jawOpen", [(10, 0.0), (20, 0.5)])
    >>> CurveOverride.from_dict(o.to_dict()) == o
    True
    >>> o.evaluate(15)
    0.25
    """

    name: str
    keys: tuple[tuple[int, float], ...]
    interpolation: str = "linear"

    def __post_init__(self) -> None:
        keys = tuple(sorted((int(f), float(v)) for f, v in self.keys))
        if not keys:
            raise ValueError(f"override of {self.name!r} has no keys")
        frames = [f for f, _ in keys]
        if len(set(frames)) != len(frames):
            raise ValueError(f"override of {self.name!r} has two keys on one frame")
        for f, v in keys:
            if f < 0:
                raise ValueError(f"override of {self.name!r} has a key on negative frame {f}")
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"override of {self.name!r} has value {v} outside [0, 1] at frame {f}")
        if self.interpolation not in INTERPOLATIONS:
            raise ValueError(f"override interpolation must be one of {INTERPOLATIONS}, got {self.interpolation!r}")
        object.__setattr__(self, "keys", keys)

    @property
    def first(self) -> int:
        """First key frame."""
        return self.keys[0][0]

    @property
    def last(self) -> int:
        """Last key frame."""
        return self.keys[-1][0]

    def evaluate(self, frames: int | np.ndarray) -> float | np.ndarray:
        """The override's value at ``frames`` (inside ``[first, last]``)."""
        t = np.asarray(frames, dtype=np.float64)
        kf = np.array([f for f, _ in self.keys], dtype=np.float64)
        kv = np.array([v for _, v in self.keys])
        if self.interpolation == "linear":
            out = np.interp(t, kf, kv)
        else:
            out = kv[np.clip(np.searchsorted(kf, t, side="right") - 1, 0, len(kv) - 1)]
        return float(out) if np.ndim(frames) == 0 else out

    def apply(self, curve: np.ndarray) -> np.ndarray:
        """A copy of ``curve`` (shape (n,)) with frames ``first..last`` replaced."""
        out = np.array(curve, dtype=np.float64)
        lo, hi = self.first, min(self.last, len(out) - 1)
        if lo <= hi:
            t = np.arange(lo, hi + 1)
            out[lo:hi + 1] = self.evaluate(t)
        return out

    def to_dict(self) -> dict:
        """A JSON-ready dictionary (for the project file)."""
        return {"name": self.name, "keys": [[f, v] for f, v in self.keys], "interpolation": self.interpolation}

    @classmethod
    def from_dict(cls, d: Mapping) -> "CurveOverride":
        """Inverse of :meth:`to_dict`."""
        return cls(name=str(d["name"]), keys=tuple((int(f), float(v)) for f, v in d["keys"]),
                   interpolation=str(d.get("interpolation", "linear")))
