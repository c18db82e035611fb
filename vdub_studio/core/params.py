"""The method's parameters as the editor sets them, and what a change of each redoes.

A field of the saved document (``core/document.py``); each field's ``effect``
metadata says how much a change recomputes (:data:`PARAM_EFFECTS`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any


#: What a parameter's change does to the result (the ``effect`` metadata of each :class:`MethodParams` field),
#: from the least to the most work: ``render`` (read per frame: only the frames are drawn again),
#: ``motion`` (the motion is brought up to date where the edit reaches), ``whole_motion`` (the
#: retrieval and enforcement of every frame are solved again), ``new_motion`` (another motion
#: altogether: the dubber or the source moved; it is rebuilt from the cached stages).
PARAM_EFFECTS = ("render", "motion", "whole_motion", "new_motion")


def _param(default: Any, effect: str = "motion") -> Any:
    """A :class:`MethodParams` field with its ``effect`` (one of :data:`PARAM_EFFECTS`)."""
    return field(default=default, metadata={"effect": effect})


@dataclass(frozen=True)
class MethodParams:
    """Parameters of the method that the editor can change in the inspector.

    Every field has a default; unknown fields in a saved file are ignored and
    missing ones take their defaults, so parameters can be added without a
    schema bump. Each field says in its metadata what its change does
    (:data:`PARAM_EFFECTS`, :func:`param_effect`).
    """

    w_b: float = _param(1.0, "whole_motion")       #: weight of the retrieval data term (paper Eq. 5)
    w_m: float = _param(10.0, "whole_motion")      #: weight of the retrieval motion term (paper Eq. 6)
    w_f: float = _param(1000.0, "whole_motion")    #: weight of the retrieval frame-jump term (paper Eq. 7)
    expressiveness: float = _param(1.0)            #: global scale of the transferred mouth motion
    match_distribution: bool = _param(False)       #: map each dubber curve onto the actor's range
    extrapolation: float = _param(1.5)             #: mouth weights are soft-limited to this multiple of the actor's range (0: off)
    closure_window: int = _param(3, "whole_motion")  #: Gaussian ramp, in frames, into and out of each closure
    detail_window: int = _param(5)                 #: temporal window, in frames, for detail smoothing
    feather_radius: float = _param(6.0)            #: composite feather, in pixels
    dubber_offset_s: float | None = _param(None, "new_motion")  #: where the dubber clip starts on the target timeline, in seconds; None (auto): its take's place in the dub stem, or 0 without a stem. A stem itself never moves
    length_policy: str = _param("pad_actor", "whole_motion")  #: unequal lengths: pad_actor | hold | trim
    interior_mode: str = _param("retrieved", "render")  #: mouth interior: retrieved | proxies
    interpolation: float = _param(1.0)             #: global mix of synthesised (1) and original (0) mouth
    seam_color_match: str = _param("none")         #: colour matching at the blend seam: none | mean_std | poisson
    english_dub: bool = _param(True)               #: the dub is in English (forced alignment can lead)
    motion_source: str = _param("video", "new_motion")  #: what moves the mouth (audio: the dub audio alone, always so without a dubber clip): video | audio
    max_yaw_deg: float = _param(42.0)              #: head yaw (degrees either way) beyond which the synthesis fades to the original (measured default: pipeline/footage.py)
    max_pitch_deg: float = _param(25.0)            #: head pitch (degrees either way) beyond which the synthesis fades to the original
    fade_frames: int = _param(4)                   #: frames over which the synthesis fades out before, and back in after, frames kept original
    keep_occluders: bool = _param(True)            #: a hand or microphone in front of the mouth keeps its original pixels (render/occlusion.py)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "MethodParams":
        """Build from a saved dictionary, ignoring unknown keys; raise ``ValueError`` on a bad value."""
        if not isinstance(d, dict):
            raise ValueError(f"params must be an object, got {type(d).__name__}")
        names = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in d.items() if k in names}).validated()

    def problems(self) -> list[str]:
        """One sentence per field whose value is unusable (empty when all are fine).

        Examples
        --------
        >>> MethodParams(w_m=-1.0, closure_window=0).problems()
        ['w_m must be a finite number >= 0, got -1.0']
        >>> MethodParams(feather_radius=float("nan")).problems()
        ['feather_radius must be a finite number in 0..500, got nan']
        """
        out = []
        for name, (lo, hi) in _PARAM_RANGES.items():
            v = getattr(self, name)
            if name == "dubber_offset_s" and v is None:
                continue
            ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and lo <= v <= hi
            if name in _INT_PARAMS:
                ok = ok and float(v).is_integer()
            if not ok:
                rng = f">= {lo:g}" if hi == math.inf else (f"<= {hi:g}" if lo == -math.inf else f"in {lo:g}..{hi:g}")
                out.append(f"{name} must be a finite {'whole ' if name in _INT_PARAMS else ''}number {rng}, got {v!r}")
        for name, allowed in _PARAM_CHOICES.items():
            if getattr(self, name) not in allowed:
                out.append(f"{name} must be one of {', '.join(allowed)}, got {getattr(self, name)!r}")
        for name in ("match_distribution", "english_dub", "keep_occluders"):
            if not isinstance(getattr(self, name), bool):
                out.append(f"{name} must be true or false, got {getattr(self, name)!r}")
        return out

    def validated(self) -> "MethodParams":
        """``self``, or ``ValueError`` naming every unusable field."""
        problems = self.problems()
        if problems:
            raise ValueError("; ".join(problems))
        return self


def param_effect(name: str) -> str:
    """What a change of the parameter ``name`` does (one of :data:`PARAM_EFFECTS`).

    Examples
    --------
    >>> param_effect("interior_mode"), param_effect("w_f"), param_effect("dubber_offset_s")
    ('render', 'whole_motion', 'new_motion')
    """
    for f in fields(MethodParams):
        if f.name == name:
            return f.metadata["effect"]
    raise ValueError(f"unknown method parameter {name!r}")


def change_effect(before: MethodParams, after: MethodParams) -> str | None:
    """The largest effect (:data:`PARAM_EFFECTS`) among the parameters that differ; None when none does.

    Examples
    --------
    >>> change_effect(MethodParams(), MethodParams(interior_mode="proxies", expressiveness=2.0))
    'motion'
    >>> change_effect(MethodParams(), MethodParams()) is None
    True
    """
    effects = [f.metadata["effect"] for f in fields(MethodParams) if getattr(before, f.name) != getattr(after, f.name)]
    return max(effects, key=PARAM_EFFECTS.index) if effects else None


#: Accepted range of each numeric parameter (inclusive).
_PARAM_RANGES: dict[str, tuple[float, float]] = {
    "w_b": (0.0, math.inf), "w_m": (0.0, math.inf), "w_f": (0.0, math.inf),
    "expressiveness": (0.0, 10.0), "extrapolation": (0.0, 100.0), "closure_window": (0, 100),
    "detail_window": (1, 101), "feather_radius": (0.0, 500.0), "dubber_offset_s": (-3600.0, 3600.0),
    "interpolation": (0.0, 1.0), "max_yaw_deg": (0.0, 90.0), "max_pitch_deg": (0.0, 90.0), "fade_frames": (0, 100),
}
_INT_PARAMS = ("closure_window", "detail_window", "fade_frames")
_PARAM_CHOICES: dict[str, tuple[str, ...]] = {
    "length_policy": ("pad_actor", "hold", "trim"),
    "interior_mode": ("retrieved", "proxies"),
    "seam_color_match": ("none", "mean_std", "poisson"),
    "motion_source": ("video", "audio"),
}
