"""Edit commands on the editor's choices: parameters, gains, curve keys, consent, face and teeth.

Each is a :class:`~vdub_studio.core.command_base.Command` that replaces one
field of the project's document (``core/document.py``) and says which
:class:`~vdub_studio.core.command_base.Aspect` it changed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from typing import Any

from vdub_studio.core.command_base import Aspect, Document, FrameRange, _Base, same_gesture
from vdub_studio.core.consent import ConsentRecord
from vdub_studio.core.curves import CurveOverride
from vdub_studio.core.document import FACE_ROLES, face_choice
from vdub_studio.core.params import MethodParams
from vdub_studio.core.project import Project


@dataclass
class SetGainCommand(_Base):
    """Set the gain of one blendshape curve.

    Changes of one curve merge only within one editing gesture (the same
    ``gesture`` token, see :func:`same_gesture`).
    """

    aspects = frozenset({Aspect.CURVES})

    curve: str
    gain: float
    _old: float | None = field(default=None, repr=False)
    _captured: bool = field(default=False, repr=False)
    gesture: Any = field(default=None, compare=False)
    id = 2
    text = "Set gain"

    def __post_init__(self) -> None:
        if not (math.isfinite(self.gain) and self.gain >= 0):
            raise ValueError(f"gain of {self.curve} must be a finite number >= 0, got {self.gain}")

    def _do(self, doc: Document) -> FrameRange:
        gains = doc.gains
        if not self._captured:
            self._old = gains.get(self.curve)
            self._captured = True
        doc.project.gains = {**gains, self.curve: float(self.gain)}
        return doc.all_frames()

    def _undo(self, doc: Document) -> FrameRange:
        gains = doc.gains
        if self._old is not None:
            gains[self.curve] = self._old
        else:
            gains.pop(self.curve, None)
        doc.project.gains = gains
        return doc.all_frames()

    def merge_with(self, other: Any) -> bool:
        if isinstance(other, SetGainCommand) and other.curve == self.curve and same_gesture(self, other):
            self.gain = other.gain
            return True
        return False


@dataclass
class SetParamCommand(_Base):
    """Set one field of :class:`MethodParams`.

    Changes of one field merge only within one editing gesture (the same
    ``gesture`` token, see :func:`same_gesture`).
    """

    aspects = frozenset({Aspect.PARAMS})

    name: str
    value: Any
    _old: Any = field(default=None, repr=False)
    gesture: Any = field(default=None, compare=False)
    id = 3

    def __post_init__(self) -> None:
        if self.name not in {f.name for f in fields(MethodParams)}:
            raise ValueError(f"unknown method parameter {self.name!r}")

    @property
    def text(self) -> str:  # type: ignore[override]
        return f"Set {self.name}"

    def _do(self, doc: Document) -> FrameRange:
        self._old = getattr(doc.project.params, self.name)
        doc.project.params = replace(doc.project.params, **{self.name: self.value})
        return doc.all_frames()

    def _undo(self, doc: Document) -> FrameRange:
        doc.project.params = replace(doc.project.params, **{self.name: self._old})
        return doc.all_frames()

    def merge_with(self, other: Any) -> bool:
        if isinstance(other, SetParamCommand) and other.name == self.name and same_gesture(self, other):
            self.value = other.value
            return True
        return False


def curve_keys(project: Project, curve: str) -> list[tuple[int, float]]:
    """The override keys ``(frame, value)`` of one curve, sorted by frame (``project`` or its snapshot)."""
    out: list[tuple[int, float]] = []
    for o in project.curve_overrides:
        if o.name == curve:
            out.extend(o.keys)
    return sorted(out)


@dataclass
class SetCurveKeyCommand(_Base):
    """Set (or with ``value=None`` delete) the override key of ``curve`` at ``frame``.

    A key drag requests one change when it ends, so every change is its own
    undo step (they never merge). The affected frames run from the previous key to the next one, where the
    override is interpolated.
    """

    aspects = frozenset({Aspect.CURVES})

    curve: str
    frame: int
    value: float | None
    _old: float | None = field(default=None, repr=False)
    _captured: bool = field(default=False, repr=False)
    id = 4
    text = "Set curve key"

    def __post_init__(self) -> None:
        if self.value is not None and not (math.isfinite(self.value) and 0.0 <= self.value <= 1.0):
            raise ValueError(f"curve key value must be in [0, 1], got {self.value}")
        if self.frame < 0:
            raise ValueError(f"curve key frame must be >= 0, got {self.frame}")

    def _span(self, doc: Document) -> FrameRange:
        frames = [f for f, _ in curve_keys(doc.project, self.curve)]
        before = [f for f in frames if f < self.frame]
        after = [f for f in frames if f > self.frame]
        lo = before[-1] if before else 0
        hi = after[0] + 1 if after else doc.timebase.n_frames
        return FrameRange(lo, hi)

    def _write(self, doc: Document, value: float | None) -> None:
        keys = dict(curve_keys(doc.project, self.curve))
        keys.pop(self.frame, None)
        if value is not None:
            keys[self.frame] = float(value)
        old = next((o for o in doc.project.curve_overrides if o.name == self.curve), None)
        others = [o for o in doc.project.curve_overrides if o.name != self.curve]
        if keys:
            others.append(CurveOverride(self.curve, tuple(sorted(keys.items())),
                                        "linear" if old is None else old.interpolation))
        doc.project.curve_overrides = others   # kept sorted by name

    def _do(self, doc: Document) -> FrameRange:
        if not self._captured:
            self._old = dict(curve_keys(doc.project, self.curve)).get(self.frame)
            self._captured = True
        before = self._span(doc)
        self._write(doc, self.value)
        return before.union(self._span(doc))

    def _undo(self, doc: Document) -> FrameRange:
        before = self._span(doc)
        self._write(doc, self._old)
        return before.union(self._span(doc))


# ------------------------------------------------------------------ consent
@dataclass
class SetConsentCommand(_Base):
    """Replace the project's consent records (an add, an edit or a removal is one undo step).

    No frame changes: consent is carried by the exports' content credentials
    (``docs/provenance.md``), not drawn.
    """

    aspects = frozenset({Aspect.CONSENT})

    records: tuple[ConsentRecord, ...]
    _old: tuple[ConsentRecord, ...] | None = field(default=None, repr=False)
    text = "Edit consent records"

    def __post_init__(self) -> None:
        self.records = tuple(r.validated() for r in self.records)

    def _do(self, doc: Document) -> FrameRange:
        if self._old is None:
            self._old = tuple(doc.project.consent)
        doc.project.consent = self.records
        return FrameRange.empty()

    def _undo(self, doc: Document) -> FrameRange:
        doc.project.consent = self._old or ()
        return FrameRange.empty()


# ------------------------------------------------------------ face and teeth
@dataclass
class SetFaceChoiceCommand(_Base):
    """Choose the face to follow in the target or the dubber clip (None: the capture's default).

    No frame changes by itself: the face is captured again by the analysis the
    editor runs after a pick.
    """

    role: str
    choice: Any
    _old: Any = field(default=None, repr=False)
    id = 41
    aspects = frozenset({Aspect.FACES})

    def __post_init__(self) -> None:
        if self.role not in FACE_ROLES:
            raise ValueError(f"role must be 'target' or 'dubber', got {self.role!r}")
        self.choice = face_choice(self.choice)

    @property
    def text(self) -> str:  # type: ignore[override]
        return f"Choose the {self.role} face"

    def _do(self, doc: Document) -> FrameRange:
        self._old = doc.project.face(self.role)
        doc.project.set_face(self.role, self.choice)
        return FrameRange.empty()

    def _undo(self, doc: Document) -> FrameRange:
        doc.project.set_face(self.role, self._old)
        return FrameRange.empty()


@dataclass
class SetTeethFrameCommand(_Base):
    """Choose the target frame the teeth proxies are built from (None: automatic); every frame may change."""

    frame: int | None
    _old: Any = field(default=None, repr=False)
    id = 40
    text = "Set teeth frame"
    aspects = frozenset({Aspect.TEETH})

    def _do(self, doc: Document) -> FrameRange:
        if self.frame is not None and not 0 <= int(self.frame) < doc.timebase.n_frames:
            raise ValueError(f"teeth frame {self.frame} is outside the shot (0..{doc.timebase.n_frames - 1})")
        self._old = doc.project.teeth_frame
        doc.project.teeth_frame = None if self.frame is None else int(self.frame)
        return doc.all_frames()

    def _undo(self, doc: Document) -> FrameRange:
        doc.project.teeth_frame = self._old
        return doc.all_frames()
