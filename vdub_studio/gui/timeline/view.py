"""The timeline widget: waveform, spectrogram, word, phone and lip-event tiers.

Time is x, tiers are y bands, and every tier follows one
:class:`TimeSelectionModel`. The view reads the project's events but never
changes them: each edit leaves as a ``*_requested`` signal, which
:func:`connect_timeline_edits` turns into a command on the undo stack.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pyqtgraph as pg
from PySide6.QtCore import QRectF, Qt, Signal
from PySide6.QtGui import QColor, QKeyEvent, QKeySequence
from PySide6.QtWidgets import QGraphicsItem, QLabel, QVBoxLayout, QWidget
from superqt.utils import qdebounced

from vdub_studio.core.commands import (
    AddEventCommand,
    DeleteEventCommand,
    Document,
    MergeEventsCommand,
    MoveBoundaryCommand,
    SetEventKindCommand,
    SetEventStatusCommand,
    SplitEventCommand,
)
from vdub_studio.core.events import EventKind, EventSource, EventStatus, LipEvent
from vdub_studio.gui.timeline.items import (BoundaryItem, BoundarySignals, EventItem, RulerAxisItem, SegmentTierItem,
                                            TierViewBox)
from vdub_studio.gui.labels import long_closure_note
from vdub_studio.gui.navigation import first_frame_in
from vdub_studio.gui.timeline.model import TimeSelectionModel
from vdub_studio.gui.timeline.spectrogram import SpectrogramLoader, SpectrogramResult

#: Default length of an event created by double-click, in seconds.
NEW_EVENT_S = 0.08
_KINDS = list(EventKind)


def _segments(items: Sequence[Any]) -> list[tuple[float, float, str]]:
    """Normalise alignment segments (objects with start/end/label, or tuples) to tuples."""
    out = []
    for s in items or ():
        if isinstance(s, (tuple, list)):
            a, b, lab = s[0], s[1], s[2] if len(s) > 2 else ""
        else:
            a, b = s.start, s.end
            lab = next((getattr(s, k) for k in ("label", "word", "phone", "text") if hasattr(s, k)), "")
        out.append((float(a), float(b), str(lab)))
    return out


class TimelineView(QWidget):
    """Praat-like tiers of the dubbed audio and the lip events."""

    boundary_move_requested = Signal(str, str, float)
    boundary_previewed = Signal(str, str, float)
    event_add_requested = Signal(float, float)
    event_delete_requested = Signal(str)
    event_split_requested = Signal(str, float)
    event_merge_requested = Signal(str, str)
    event_kind_requested = Signal(str, str)
    event_status_requested = Signal(str, str)
    play_range_requested = Signal(float, float)
    status_message = Signal(str)   #: a one-line note for the status bar (nothing to do, none left)

    def __init__(self, model: TimeSelectionModel, doc: Document, *, audio: np.ndarray | None = None,
                 rate: int = 16000, words: Sequence[Any] = (), phones: Sequence[Any] = (),
                 max_hz: float = 5000.0, context_s: float = 0.5, synchronous: bool = False,
                 parent: QWidget | None = None) -> None:
        super().__init__(parent)
        self.model, self.doc = model, doc
        self.context_s = context_s
        self.synchronous = synchronous
        #: (event id, edge, time) of the boundary last clicked or dragged: B plays around it
        self.last_boundary: tuple[str, str, float] | None = None
        self.setFocusPolicy(Qt.FocusPolicy.StrongFocus)
        self.graphics = pg.GraphicsLayoutWidget()
        self.graphics.setBackground((30, 30, 34))
        lay = QVBoxLayout(self)
        lay.setContentsMargins(0, 0, 0, 0)
        lay.addWidget(self.graphics)
        #: "analysing... 40 %" over the tiers while the analysis runs (hidden otherwise)
        self.busy_label = QLabel("", self.graphics)
        self.busy_label.setStyleSheet("color: #fff; background: rgba(40, 90, 170, 210); padding: 2px 8px;")
        self.busy_label.move(48, 4)
        self.busy_label.hide()

        self.plots: dict[str, pg.PlotItem] = {}
        # (tier, preferred height, least height): at 1280x720 the timeline dock is ~220 px tall,
        # and every tier must still show its labels (the events tier carries the time axis)
        for row, (name, height, least) in enumerate((("waveform", 70, 26), ("spectrogram", 90, 34),
                                                     ("words", 32, 18), ("phones", 32, 18), ("events", 64, 60))):
            vb = TierViewBox(select_by_drag=name in ("waveform", "spectrogram"))
            vb.span_dragged.connect(lambda a, b: self.model.set_selection(a, b))
            self.graphics.addLabel(name, row=row, col=0, color="#bbb", size="8pt")
            axes = {"bottom": RulerAxisItem(on_scrub=self.scrub_to)} if name == "events" else None
            plot = self.graphics.addPlot(row=row, col=1, viewBox=vb, axisItems=axes)
            plot.setPreferredHeight(height)
            plot.setMinimumHeight(least)
            plot.hideButtons()
            plot.setMenuEnabled(False)
            plot.getAxis("left").setWidth(42)
            # amplitude numbers say nothing to an editor (and overlap when the tier is short)
            plot.getAxis("left").setStyle(showValues=name == "spectrogram")
            if name != "spectrogram":
                plot.getAxis("left").setTicks([[]])
            else:
                plot.getAxis("left").setTicks([[(0, "0"), (max_hz / 2, f"{max_hz / 2000:g}k"),
                                                (max_hz, f"{max_hz / 1000:g}k Hz")]])
            plot.showAxis("bottom", name == "events")
            if name == "events":
                plot.getAxis("bottom").setHeight(26)
            if name not in ("waveform", "spectrogram"):
                plot.setYRange(0, 1, padding=0)
            vb.setLimits(xMin=0.0, xMax=model.duration, minXRange=model.MIN_SPAN)
            if self.plots:
                plot.setXLink(self.plots["waveform"])
            vb.clicked.connect(lambda x, n=name: self._tier_clicked(n, x))
            vb.double_clicked.connect(lambda x, n=name: self._tier_double_clicked(n, x))
            self.plots[name] = plot
        self.graphics.ci.layout.setSpacing(0)
        self._master = self.plots["waveform"]

        self.playheads = []
        for plot in self.plots.values():
            line = pg.InfiniteLine(model.playhead, angle=90, movable=False, pen=pg.mkPen((255, 80, 80), width=1))
            line.setZValue(20)
            plot.addItem(line, ignoreBounds=True)
            self.playheads.append(line)
        self.selection_region = pg.LinearRegionItem((0, 0), movable=False,
                                                    brush=pg.mkBrush(QColor(255, 255, 255, 30)))
        self.plots["waveform"].addItem(self.selection_region, ignoreBounds=True)
        #: The in/out marks, shaded on every tier (hidden until a mark is set).
        self.mark_regions = []
        for plot in self.plots.values():
            region = pg.LinearRegionItem((0, 0), movable=False, brush=pg.mkBrush(QColor(80, 140, 255, 40)),
                                         pen=pg.mkPen(QColor(80, 160, 255), width=2))
            region.setZValue(-5)
            region.hide()
            plot.addItem(region, ignoreBounds=True)
            self.mark_regions.append(region)
        self.ruler = self.plots["events"].getAxis("bottom")
        #: The shot's in and out on the reel and any cut inside its clip: (mark, lines on every tier, label).
        self.shot_mark_items: list[tuple[Any, list[pg.InfiniteLine], pg.TextItem]] = []

        self.wave_item = pg.PlotDataItem(pen=pg.mkPen((120, 200, 255)))
        self.wave_item.setDownsampling(auto=True, method="peak")
        self.wave_item.setClipToView(True)
        self.plots["waveform"].addItem(self.wave_item)
        self.spec_item = pg.ImageItem()
        lut = np.repeat(np.linspace(255, 0, 256)[:, None], 3, axis=1).astype(np.uint8)
        self.spec_item.setLookupTable(lut)
        self.plots["spectrogram"].addItem(self.spec_item)
        self.plots["spectrogram"].setYRange(0, max_hz, padding=0)

        self.signals = BoundarySignals(self)
        self.signals.boundary_move_requested.connect(self.boundary_move_requested)
        self.signals.boundary_previewed.connect(self.boundary_previewed)
        self.signals.boundary_previewed.connect(self._boundary_touched)
        self.signals.boundary_move_requested.connect(self._boundary_touched)
        self.signals.boundary_move_requested.connect(self._warn_long_closure)
        self.signals.boundary_clicked.connect(self._boundary_clicked)
        self.event_items: dict[str, EventItem] = {}
        self.boundary_items: list[BoundaryItem] = []
        self._shown: dict[str, LipEvent] = {}
        self._edges: dict[str, list[BoundaryItem]] = {}
        self.tier_items: dict[str, SegmentTierItem] = {
            "words": SegmentTierItem(QColor(90, 110, 90, 120)),
            "phones": SegmentTierItem(QColor(90, 90, 120, 120)),
        }
        for tier, item in self.tier_items.items():
            self.plots[tier].addItem(item)
        # The playhead moves every 20 ms while playing and the plots repaint under it:
        # the static items paint into a cached pixmap, redrawn only on zoom or new data.
        for item in (self.wave_item.curve, self.spec_item, *self.tier_items.values()):
            item.setCacheMode(QGraphicsItem.CacheMode.DeviceCoordinateCache)
        self.words: list[tuple[float, float, str]] = []
        self.phones: list[tuple[float, float, str]] = []

        self.spectrogram: SpectrogramLoader | None = None
        self.set_audio(audio, rate, max_hz=max_hz)
        self.set_alignment(words, phones)
        self.refresh_events()

        self._syncing = False
        self._master.getViewBox().sigXRangeChanged.connect(self._view_range_changed)
        model.window_changed.connect(self._model_window_changed)
        model.playhead_moved.connect(self._playhead_moved)
        model.selection_changed.connect(lambda a, b: self.selection_region.setRegion((a, b)))
        model.event_selected.connect(self._event_selected)
        model.marks_changed.connect(self._marks_changed)
        self._model_window_changed(*model.window)
        self._request_spectrogram_later = qdebounced(self._request_spectrogram, 120)

    # ---------------------------------------------------------------- data
    def set_busy(self, text: str) -> None:
        """Say what is being computed over the tiers ("" hides it)."""
        self.busy_label.setText(text)
        self.busy_label.adjustSize()
        self.busy_label.setVisible(bool(text))
        self.busy_label.raise_()

    def set_shot_marks(self, marks: Sequence[Any]) -> None:
        """Draw where a reel's shot starts and ends, and any cut inside its clip (``ShotMark``s; empty clears).

        In and out are solid lines with the record timecode beside them, a cut
        a dashed orange one: a cut inside a shot means the shot list missed it.
        """
        for _mark, lines, label in self.shot_mark_items:
            for plot, line in zip(self.plots.values(), lines):
                plot.removeItem(line)
            self.plots["waveform"].removeItem(label)
        self.shot_mark_items = []
        for mark in marks:
            cut = mark.kind == "cut"
            pen = pg.mkPen(QColor(255, 160, 40) if cut else QColor(120, 230, 140), width=2,
                           style=Qt.PenStyle.DashLine if cut else Qt.PenStyle.SolidLine)
            lines = []
            for plot in self.plots.values():
                line = pg.InfiniteLine(mark.seconds, angle=90, movable=False, pen=pen)
                line.setZValue(15)
                plot.addItem(line, ignoreBounds=True)
                lines.append(line)
            # the label stays inside the shot: right of the in and of a cut, left of the out
            label = pg.TextItem(mark.label, color=pen.color(), anchor=(1.0, 0.0) if mark.kind == "out" else (0.0, 0.0))
            label.setZValue(16)
            self.plots["waveform"].addItem(label, ignoreBounds=True)
            self.shot_mark_items.append((mark, lines, label))
        self._place_mark_labels()

    def _place_mark_labels(self) -> None:
        """Keep the marks' labels at the top of the waveform tier as it zooms."""
        if not self.shot_mark_items:
            return
        (_, y1) = self.plots["waveform"].getViewBox().viewRange()[1]
        for mark, _lines, label in self.shot_mark_items:
            label.setPos(mark.seconds, y1)

    def set_audio(self, audio: np.ndarray | None, rate: int, *, max_hz: float = 5000.0) -> None:
        """Show a mono waveform (float samples) and prepare its spectrogram."""
        old = getattr(self, "spectrogram", None)
        if old is not None:  # a late result of the old audio must not paint over the new one
            old.spectrogram_ready.disconnect(self._show_spectrogram)
            old.latest += 1
        if audio is None or len(audio) == 0:
            self.wave_item.setData([], [])
            self.spectrogram = None
            return
        audio = np.asarray(audio, dtype=np.float32)
        if audio.ndim > 1:
            audio = audio.mean(axis=1)
        self.audio, self.rate = audio, int(rate)
        self.wave_item.setData(np.arange(len(audio), dtype=np.float64) / rate, audio)
        peak = float(np.max(np.abs(audio))) or 1.0
        self.plots["waveform"].setYRange(-peak, peak, padding=0.05)
        self._place_mark_labels()
        self.spectrogram = SpectrogramLoader(audio, rate, max_hz=max_hz, synchronous=self.synchronous, parent=self)
        self.spectrogram.spectrogram_ready.connect(self._show_spectrogram)

    def set_alignment(self, words: Sequence[Any], phones: Sequence[Any]) -> None:
        """Show the word and phone tiers (read-only here; TextGrid import replaces them).

        Each tier is one item that paints its visible intervals, so a long
        shot's phones cost no more to show than a short one's.
        """
        words, phones = _segments(words), _segments(phones)
        if words == getattr(self, "words", None) and phones == getattr(self, "phones", None):
            return
        self.words, self.phones = words, phones
        self.tier_items["words"].set_segments(words)
        self.tier_items["phones"].set_segments(phones)

    def refresh_events(self) -> None:
        """Bring the lip-event tier up to date with the project (after any command).

        Items are kept per event id: an edited event is updated in place, only
        added and deleted events add or remove items, and the neighbours' drag
        bounds are recomputed for all (cheap), so an edit costs the same on a
        long shot.
        """
        plot = self.plots["events"]
        events = sorted(self.doc.events, key=lambda e: e.start)
        current = {e.id: e for e in events}
        for eid in [eid for eid in self._shown if eid not in current]:
            plot.removeItem(self.event_items.pop(eid))
            for b in self._edges.pop(eid):
                plot.removeItem(b)
            del self._shown[eid]
        if self.last_boundary is not None:   # B follows the boundary; a deleted event's is gone
            eid, edge, _ = self.last_boundary
            self.last_boundary = (eid, edge, getattr(current[eid], edge)) if eid in current else None
        frame = 1.0 / self.model.fps
        for i, e in enumerate(events):
            prev_end = events[i - 1].end if i else 0.0
            next_start = events[i + 1].start if i + 1 < len(events) else self.model.duration
            bounds = {"start": (prev_end, e.end - frame), "end": (e.start + frame, next_start)}
            if e.id not in self._shown:
                item = EventItem(e, self._event_clicked)
                item.set_selected(e.id == self.model.selected_event)
                plot.addItem(item)
                self.event_items[e.id] = item
                edges = []
                for edge, pos in (("start", e.start), ("end", e.end)):
                    b = BoundaryItem(e.id, edge, pos, bounds=bounds[edge], snap=self.model.snap, emitter=self.signals)
                    plot.addItem(b, ignoreBounds=True)
                    edges.append(b)
                self._edges[e.id] = edges
            elif self._shown[e.id] != e:
                self.event_items[e.id].set_event(e)
            self._shown[e.id] = e
            for b in self._edges[e.id]:
                b.bounds = bounds[b.edge]
                if not b.moving and b.value() != getattr(e, b.edge):
                    b.setValue(getattr(e, b.edge))
        self.boundary_items = [b for e in events for b in self._edges[e.id]]
        if self.model.selected_event and self.model.selected_event not in self.event_items:
            self.model.select_event("")
        elif self.model.selected_event:   # a moved or merged event: the selection shading follows it
            e = current[self.model.selected_event]
            self.model.set_selection(e.start, e.end)

    def boundary(self, event_id: str, edge: str) -> BoundaryItem:
        """The boundary item of one event edge."""
        return next(b for b in self.boundary_items if (b.event_id, b.edge) == (event_id, edge))

    # ------------------------------------------------------------ syncing
    def _view_range_changed(self, _vb, rng) -> None:
        if self._syncing:
            return
        self._syncing = True
        try:
            self.model.set_window(float(rng[0]), float(rng[1]))
        finally:
            self._syncing = False
        self._request_spectrogram_later()

    def _model_window_changed(self, a: float, b: float) -> None:
        if not self._syncing:
            self._syncing = True
            try:
                self._master.setXRange(a, b, padding=0)
            finally:
                self._syncing = False
        if self.synchronous:
            self._request_spectrogram()
        else:
            getattr(self, "_request_spectrogram_later", self._request_spectrogram)()

    def _request_spectrogram(self) -> None:
        if self.spectrogram is not None:
            self.spectrogram.request(*self.model.window)

    def _show_spectrogram(self, r: SpectrogramResult) -> None:
        self.spec_item.setImage(r.image, levels=(0, 255), autoLevels=False)
        self.spec_item.setRect(QRectF(r.t0, 0.0, r.t1 - r.t0, r.max_hz))

    def _playhead_moved(self, t: float) -> None:
        for line in self.playheads:
            line.setValue(t)

    def _marks_changed(self, a: float, b: float) -> None:
        rng = self.model.marked_range()
        for region in self.mark_regions:
            region.setVisible(rng is not None)
            if rng is not None:
                region.setRegion(rng)

    def scrub_to(self, t: float) -> None:
        """The ruler was clicked or dragged: the playhead goes to the frame under the pointer."""
        self.model.set_frame(self.model.timebase.frame_at(t))

    def _event_selected(self, event_id: str) -> None:
        for eid, item in self.event_items.items():
            item.set_selected(eid == event_id)

    # ------------------------------------------------------------- clicks
    def _tier_clicked(self, tier: str, x: float) -> None:
        self.model.set_frame(self.model.timebase.frame_at(x))   # on a frame, as the previews are
        segs = self.words if tier == "words" else self.phones if tier == "phones" else []
        for a, b, _ in segs:
            if a <= x < b:
                self.model.set_selection(a, b)
        if tier == "events":
            self.model.select_event("")

    def _tier_double_clicked(self, tier: str, x: float) -> None:
        if tier != "events":
            return
        span = self.free_span_at(x)
        if span is not None:
            self.event_add_requested.emit(*span)

    def free_span_at(self, x: float) -> tuple[float, float] | None:
        """A frame-snapped new event around ``x`` that overlaps no event (None if no room)."""
        frame = 1.0 / self.model.fps
        lo, hi = 0.0, self.model.duration
        for e in self.doc.events:
            if e.start <= x < e.end:
                return None
            if e.end <= x:
                lo = max(lo, e.end)
            if e.start > x:
                hi = min(hi, e.start)
        a = max(self.model.snap(x - NEW_EVENT_S / 2), lo)
        b = min(max(self.model.snap(x + NEW_EVENT_S / 2), a + frame), hi)
        return (a, b) if b - a >= frame - 1e-9 else None

    def _event_clicked(self, event_id: str) -> None:
        e = self.doc.event(event_id)
        self.model.select_event(event_id, e.start, e.end)
        self.setFocus()

    def _boundary_clicked(self, event_id: str, edge: str, t: float) -> None:
        self.last_boundary = (event_id, edge, t)
        self.model.set_playhead(t)

    def _warn_long_closure(self, event_id: str, edge: str, t: float) -> None:
        """A closure stretched past ``labels.LONG_CLOSURE_S`` is allowed, and said: lips rarely stay shut that long."""
        try:
            e = self.doc.event(event_id)
        except KeyError:
            return
        a, b = (t, e.end) if edge == "start" else (e.start, t)
        note = long_closure_note(e.kind, a, b)
        if note:
            self.status_message.emit(note)

    def _boundary_touched(self, event_id: str, edge: str, t: float) -> None:
        """A boundary being dragged (or dropped) becomes the one B plays around; its event follows the drag."""
        self.last_boundary = (event_id, edge, t)
        item = self.event_items.get(event_id)
        if item is not None:
            item.preview(edge, t)
            if self.model.selected_event == event_id:
                self.selection_region.setRegion((item.start, item.end))

    # --------------------------------------------------------------- keys
    def selected(self) -> LipEvent | None:
        """The selected event, if any."""
        try:
            return self.doc.event(self.model.selected_event) if self.model.selected_event else None
        except KeyError:
            return None

    def first_frame_of(self, e: LipEvent) -> int:
        """The first frame whose centre lies in ``e`` (where the viewers show its badge)."""
        return first_frame_in(e.start, self.model.fps, self.model.timebase.n_frames)

    def _walk_unverified(self, direction: int) -> str:
        events = sorted(self.doc.events, key=lambda e: e.start)
        pending = [e for e in events if e.status is not EventStatus.VERIFIED]
        if not pending:
            self.status_message.emit(f"all {len(events)} events are verified" if events else "there are no events")
            return ""
        here = self.model.frame
        if direction > 0:
            later = [e for e in pending if self.first_frame_of(e) > here]
            e = (later or pending)[0]
        else:
            earlier = [e for e in pending if self.first_frame_of(e) < here]
            e = (earlier or pending)[-1]
        self.model.set_frame(self.first_frame_of(e))
        self.model.select_event(e.id, e.start, e.end)
        a, b = self.model.window
        if not (a <= e.start and e.end <= b):
            self.model.set_window(e.start - (b - a) / 2, e.start + (b - a) / 2)
        left = len(pending) - (1 if e.status is not EventStatus.VERIFIED else 0)
        self.status_message.emit(f"{len(pending)} unverified: V marks this one verified"
                                 + ("" if left else " (the last one)"))
        return e.id

    def next_unverified(self) -> str:
        """Select the next unverified event after the playhead (wrapping); returns its id (N)."""
        return self._walk_unverified(1)

    def previous_unverified(self) -> str:
        """Select the previous unverified event before the playhead (wrapping; Shift+N)."""
        return self._walk_unverified(-1)

    def _need_selection(self, what: str) -> None:
        self.status_message.emit(f"{what}: select an event first (click it, or N for the next unverified)")

    # ------------------------------------------------------- key actions
    def delete_selected(self) -> bool:
        """Delete the selected event (Delete / Backspace)."""
        e = self.selected()
        if e:
            self.event_delete_requested.emit(e.id)
        else:
            self._need_selection("Delete")
        return bool(e)

    def split_selected(self) -> bool:
        """Split the selected event at the playhead (S)."""
        e = self.selected()
        if e:
            self.event_split_requested.emit(e.id, self.model.snap(self.model.playhead))
        else:
            self._need_selection("Split")
        return bool(e)

    def merge_selected(self) -> bool:
        """Merge the selected event with the next one, when that starts within :data:`MERGE_GAP_S` (M)."""
        e = self.selected()
        if not e:
            self._need_selection("Merge")
            return False
        later = sorted((x for x in self.doc.events if x.start >= e.end - 1e-9 and x.id != e.id),
                       key=lambda x: x.start)
        if not later or later[0].start - e.end > MERGE_GAP_S:
            return False
        self.event_merge_requested.emit(e.id, later[0].id)
        return True

    def cycle_kind(self) -> bool:
        """Give the selected event the next kind (menu only: a blind key must never change an event)."""
        e = self.selected()
        if e:
            self.event_kind_requested.emit(e.id, _KINDS[(_KINDS.index(e.kind) + 1) % len(_KINDS)].value)
        return bool(e)

    def set_selected_kind(self, kind: EventKind) -> bool:
        """Make the selected event a closure, labiodental, rounding or mix (Alt+1..4)."""
        e = self.selected()
        if e and e.kind is not kind:
            self.event_kind_requested.emit(e.id, kind.value)
        return bool(e)

    def kind_bilabial(self) -> bool:
        return self.set_selected_kind(EventKind.BILABIAL)

    def kind_labiodental(self) -> bool:
        return self.set_selected_kind(EventKind.LABIODENTAL)

    def kind_rounding(self) -> bool:
        return self.set_selected_kind(EventKind.ROUNDING)

    def kind_mix(self) -> bool:
        return self.set_selected_kind(EventKind.MIX)

    def toggle_verified(self) -> bool:
        """Mark the selected event verified, or a verified one back to edited (V)."""
        e = self.selected()
        if not e:
            self._need_selection("Verify")
        if e:
            new = EventStatus.EDITED if e.status is EventStatus.VERIFIED else EventStatus.VERIFIED
            self.event_status_requested.emit(e.id, new.value)
        return bool(e)

    def play_selection(self) -> bool:
        """Play the selected span (P)."""
        a, b = self.model.selection
        if b > a:
            self.play_range_requested.emit(a, b)
        return b > a

    def play_around_boundary(self) -> bool:
        """Play ``context_s`` around the boundary last clicked or dragged (B)."""
        if not self.last_boundary:
            return False
        t = self.last_boundary[2]
        self.play_range_requested.emit(max(t - self.context_s / 2, 0.0), t + self.context_s / 2)
        return True

    def zoom_in(self) -> bool:
        """Halve the visible span (+)."""
        self.model.zoom(0.5)
        return True

    def zoom_out(self) -> bool:
        """Double the visible span (-)."""
        self.model.zoom(2.0)
        return True

    def keyPressEvent(self, ev: QKeyEvent) -> None:
        # the same keys are window shortcuts (MainWindow's Timeline menu); this keeps the
        # widget usable on its own (tests, embedding)
        name = _KEY_ACTIONS.get(ev.keyCombination().toCombined())
        if name is None:
            super().keyPressEvent(ev)
            return
        getattr(self, name)()
        ev.accept()


#: The timeline's key actions: (menu text, keys, method of TimelineView). Praat / Aegisub habits,
#: kept off the keys an NLE user presses without looking (J K L I O, Space, arrows, Home/End):
#: those are the transport's. The event kinds are Alt+1..4, never a single letter.
KEY_ACTIONS = (
    ("Next unverified event", ("N",), "next_unverified"),
    ("Previous unverified event", ("Shift+N",), "previous_unverified"),
    ("Delete event", ("Delete", "Backspace"), "delete_selected"),
    ("Split event at playhead", ("S",), "split_selected"),
    ("Merge with next event", ("M",), "merge_selected"),
    ("Kind: closure (bilabial)", ("Alt+1",), "kind_bilabial"),
    ("Kind: labiodental", ("Alt+2",), "kind_labiodental"),
    ("Kind: rounding", ("Alt+3",), "kind_rounding"),
    ("Kind: mix", ("Alt+4",), "kind_mix"),
    ("Next event kind", (), "cycle_kind"),
    ("Toggle verified", ("V",), "toggle_verified"),
    ("Play selection", ("P",), "play_selection"),
    ("Play around boundary", ("B",), "play_around_boundary"),
    ("Zoom in", ("+", "="), "zoom_in"),
    ("Zoom out", ("-",), "zoom_out"),
)
#: Longest gap (s) between two events that Merge joins; farther apart it is a mistake, not a merge.
MERGE_GAP_S = 0.25
_KEY_ACTIONS = {QKeySequence(key)[0].toCombined(): method for _text, keys, method in KEY_ACTIONS for key in keys}


def connect_timeline_edits(view: TimelineView, controller) -> None:
    """Turn the timeline's requests into commands on ``controller`` (an EditController)."""
    push = controller.push
    view.boundary_move_requested.connect(lambda eid, edge, t: push(MoveBoundaryCommand(eid, edge, t)))
    view.event_add_requested.connect(
        lambda a, b: push(AddEventCommand(LipEvent(a, b, EventKind.BILABIAL, EventStatus.EDITED,
                                                   source=EventSource.MANUAL))))
    view.event_delete_requested.connect(lambda eid: push(DeleteEventCommand(eid)))
    view.event_split_requested.connect(lambda eid, t: push(SplitEventCommand(eid, t)))
    view.event_merge_requested.connect(lambda a, b: push(MergeEventsCommand(a, b)))
    view.event_kind_requested.connect(lambda eid, k: push(SetEventKindCommand(eid, EventKind(k))))
    view.event_status_requested.connect(lambda eid, s: push(SetEventStatusCommand(eid, EventStatus(s))))
    controller.events_changed.connect(view.refresh_events)
