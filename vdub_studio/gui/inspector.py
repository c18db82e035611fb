"""The inspector: the method parameters, each with a plain label, its unit and a one-line tip.

The words are :data:`vdub_studio.gui.labels.PARAMS` (the code's names and the
paper's equations stay in the docs); the choices of a drop-down come from
the ``#:`` comments of :class:`~vdub_studio.core.project.MethodParams`, so a
new choice appears without touching the window. Every change is a command.
"""

from __future__ import annotations

import inspect
import re
from dataclasses import fields

from PySide6.QtWidgets import (QCheckBox, QComboBox, QDoubleSpinBox, QFormLayout, QHBoxLayout, QLabel, QPushButton,
                               QSpinBox, QWidget)

from vdub_studio.core.commands import SetParamCommand, SetTeethFrameCommand
from vdub_studio.core.project import MethodParams
from vdub_studio.gui.labels import PARAMS, Param
from vdub_studio.gui.undo import GestureClock
from vdub_studio.pipeline.timing import MIN_SUGGESTION_CONFIDENCE

TEETH_TIP = ("The shot frame the built teeth are made from (Mouth interior: built teeth): "
             "Auto picks the frame that shows the teeth best; 'Use current frame' takes the playhead's frame")

SUGGESTION_TIP = ("Where the dubber clip would line up the dub with the actor's own speech (from the two voice "
                  "envelopes). Never applied by itself; the button applies it (one undo step) when its confidence "
                  f"is at least {MIN_SUGGESTION_CONFIDENCE}. A dub stem is conformed to the picture: nothing to suggest")

RANGES = {"w_b": (0.0, 1e4), "w_m": (0.0, 1e4), "w_f": (0.0, 1e5), "expressiveness": (0.0, 3.0),
          "extrapolation": (0.0, 5.0), "feather_radius": (0.0, 64.0), "dubber_offset_s": (-30.0, 30.0),
          "interpolation": (0.0, 1.0), "closure_window": (0, 25), "detail_window": (1, 25),
          "max_yaw_deg": (0.0, 90.0), "max_pitch_deg": (0.0, 90.0), "fade_frames": (0, 25)}

#: One arrow step of each number field, in the parameter's unit (defaults: w_b 1, w_m 10, w_f 1000;
#: the windows are in frames, the feather in pixels, the offset in seconds).
STEPS = {"w_b": 0.1, "w_m": 1.0, "w_f": 50.0, "expressiveness": 0.05, "extrapolation": 0.05,
         "feather_radius": 0.5, "interpolation": 0.05, "dubber_offset_s": 0.01,
         "closure_window": 1, "detail_window": 1, "max_yaw_deg": 1.0, "max_pitch_deg": 1.0, "fade_frames": 1}


def param_docs() -> dict[str, str]:
    """``{field: comment}`` read from the ``#:`` comments of MethodParams."""
    src = inspect.getsource(MethodParams)
    return {m.group(1): m.group(2).strip() for m in re.finditer(r"^\s+(\w+):[^\n]*?#:\s*(.+)$", src, re.M)}


def _choices(doc: str) -> list[str]:
    m = re.search(r":\s*([\w]+(?:\s*\|\s*[\w]+)+)\s*$", doc)
    return [c.strip() for c in m.group(1).split("|")] if m else []


class InspectorPanel(QWidget):
    """Form of the method parameters; edits go through the controller."""

    def __init__(self, controller, parent: QWidget | None = None, *, model=None) -> None:
        super().__init__(parent)
        self.controller = controller
        self.model = model
        self.widgets: dict[str, QWidget] = {}
        self._updating = False
        self.gestures = GestureClock()  # a burst of steps of one field is one undo step
        docs = param_docs()
        form = QFormLayout(self)
        for f in fields(MethodParams):
            value = getattr(controller.doc.project.params, f.name)
            words = PARAMS.get(f.name) or Param(f.name.replace("_", " ").capitalize(), "", docs.get(f.name, ""))
            w = self._make(f.name, value, docs.get(f.name, ""), words)
            w.setToolTip(words.tip)
            label = words.label + (f" ({words.unit})" if words.unit and words.unit != "weight" else "")
            form.addRow(label, w)
            form.labelForField(w).setToolTip(words.tip)
        form.addRow("Suggested dubber delay", self._suggestion_row())
        form.addRow("Teeth from frame", self._teeth_row())
        form.labelForField(self.teeth_label.parentWidget()).setToolTip(TEETH_TIP)
        controller.params_changed.connect(self.refresh)
        controller.teeth_changed.connect(self.refresh)
        self.refresh()

    def _make(self, name: str, value, doc: str, words: Param) -> QWidget:
        choices = _choices(doc)
        if isinstance(value, bool):
            w = QCheckBox()
            w.toggled.connect(lambda v, n=name: self._edit(n, bool(v)))
        elif choices:
            w = QComboBox()
            for c in choices:
                w.addItem((words.choices or {}).get(c, c.replace("_", " ")), c)
            w.currentIndexChanged.connect(lambda i, n=name, box=w: self._edit(n, box.itemData(i)))
        elif isinstance(value, int):
            lo, hi = RANGES.get(name, (0, 1000))
            w = QSpinBox(minimum=int(lo), maximum=int(hi), singleStep=int(STEPS.get(name, 1)))
            w.setKeyboardTracking(False)  # typing "12" is one edit, committed by Enter or leaving the field
            w.valueChanged.connect(lambda v, n=name: self._edit(n, int(v), gesture=True))
            w.editingFinished.connect(self.gestures.end)
        elif name == "dubber_offset_s":
            w = QWidget()
            auto = QCheckBox("auto")
            spin = QDoubleSpinBox(minimum=-30.0, maximum=30.0, decimals=3, singleStep=STEPS[name])
            spin.setKeyboardTracking(False)
            spin.editingFinished.connect(self.gestures.end)
            lay = QHBoxLayout(w)
            lay.setContentsMargins(0, 0, 0, 0)
            lay.addWidget(auto)
            lay.addWidget(spin)
            w.auto, w.spin = auto, spin
            auto.toggled.connect(lambda on: self._edit(name, None if on else float(spin.value())))
            spin.valueChanged.connect(lambda v: None if auto.isChecked() else self._edit(name, float(v), gesture=True))
        else:
            lo, hi = RANGES.get(name, (0.0, 1e4))
            w = QDoubleSpinBox(minimum=lo, maximum=hi, decimals=3, singleStep=STEPS.get(name, 0.1))
            w.setKeyboardTracking(False)
            w.valueChanged.connect(lambda v, n=name: self._edit(n, float(v), gesture=True))
            w.editingFinished.connect(self.gestures.end)
        self.widgets[name] = w
        return w

    def _suggestion_row(self) -> QWidget:
        """Where the dub would line up with the actor's speech: shown, applied only by the button."""
        w = QWidget()
        w.setToolTip(SUGGESTION_TIP)
        lay = QHBoxLayout(w)
        lay.setContentsMargins(0, 0, 0, 0)
        self.suggestion_label = QLabel("not analysed yet")
        self.apply_suggestion = QPushButton("Apply suggested offset")
        self.apply_suggestion.setToolTip(SUGGESTION_TIP)
        self.apply_suggestion.clicked.connect(self._apply_suggestion)
        lay.addWidget(self.suggestion_label, 1)
        lay.addWidget(self.apply_suggestion)
        return w

    def _summary(self) -> dict:
        """The last analysis's summary (none for a bare document)."""
        session = self.controller.session
        return {} if session is None else session.summary

    def _suggestion(self) -> tuple[float | None, float, str]:
        a = self._summary()
        return a.get("suggested_offset_s"), float(a.get("suggestion_confidence") or 0.0), a.get("suggestion_note", "")

    def _apply_suggestion(self) -> None:
        value, conf, _ = self._suggestion()
        if value is not None and conf >= MIN_SUGGESTION_CONFIDENCE:
            self._edit("dubber_offset_s", float(value))

    def _show_suggestion(self) -> None:
        value, conf, note = self._suggestion()
        if value is None:
            text = note or "not analysed yet"
        else:
            text = f"{value:+.3f} s, confidence {conf:.2f}" + ("" if conf >= MIN_SUGGESTION_CONFIDENCE else " (low)")
        self.suggestion_label.setText(text)
        self.apply_suggestion.setEnabled(value is not None and conf >= MIN_SUGGESTION_CONFIDENCE
                                         and self.controller.doc.project.params.dubber_offset_s != value)

    def _teeth_row(self) -> QWidget:
        w = QWidget()
        w.setToolTip(TEETH_TIP)
        lay = QHBoxLayout(w)
        lay.setContentsMargins(0, 0, 0, 0)
        self.teeth_label = QLabel("auto")
        self.teeth_auto = QPushButton("Auto")
        self.teeth_current = QPushButton("Use current frame")
        for b in (self.teeth_auto, self.teeth_current):
            b.setToolTip(TEETH_TIP)
        self.teeth_current.setEnabled(self.model is not None)
        self.teeth_auto.clicked.connect(lambda: self.set_teeth_frame(None))
        self.teeth_current.clicked.connect(lambda: self.model is not None and self.set_teeth_frame(self.model.frame))
        lay.addWidget(self.teeth_label, 1)
        lay.addWidget(self.teeth_auto)
        lay.addWidget(self.teeth_current)
        return w

    def set_teeth_frame(self, frame: int | None) -> None:
        """Build the teeth proxies from target frame ``frame`` (None: automatic); one undo step."""
        if self.controller.doc.project.teeth_frame != frame:
            self.controller.push(SetTeethFrameCommand(frame))

    def _edit(self, name: str, value, gesture: bool = False) -> None:
        if not self._updating and getattr(self.controller.doc.project.params, name) != value:
            self.controller.push(SetParamCommand(name, value, gesture=self.gestures.token(name) if gesture else None))

    def refresh(self) -> None:
        """Show the project's current parameters."""
        self._updating = True
        try:
            self._show_suggestion()
            k = self.controller.doc.project.teeth_frame
            self.teeth_label.setText("auto" if k is None else f"frame {k}")
            self.teeth_auto.setEnabled(k is not None)
            p = self.controller.doc.project.params
            for name, w in self.widgets.items():
                v = getattr(p, name)
                if isinstance(w, QCheckBox):
                    w.setChecked(bool(v))
                elif isinstance(w, QComboBox):
                    w.setCurrentIndex(max(w.findData(str(v)), 0))
                elif name == "dubber_offset_s":
                    w.auto.setChecked(v is None)
                    w.spin.setEnabled(v is not None)
                    est = self._summary().get("dubber_offset_s")
                    if v is not None or est is not None:
                        w.spin.setValue(float(v if v is not None else est))
                else:
                    w.setValue(v)
        finally:
            self._updating = False
