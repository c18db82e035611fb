"""The timeline as an editor uses it: drags, clicks and keys become undoable commands."""

from __future__ import annotations

import pytest
from PySide6.QtCore import Qt
from PySide6.QtGui import QFont

from vdub_studio.core.commands import Document
from vdub_studio.core.events import EventKind, EventSource, EventStatus
from vdub_studio.gui.timeline import TimelineView, TimeSelectionModel, connect_timeline_edits
from vdub_studio.gui.timeline.items import KIND_COLOURS, SegmentTierItem, paint_label
from vdub_studio.gui.timeline.spectrogram import SpectrogramLoader, compute_spectrogram
from vdub_studio.gui.undo import EditController

from helpers import click, drag, view_point


@pytest.fixture
def timeline(qtbot, session):
    doc = Document(session.project, session.timebase)
    model = TimeSelectionModel(session.timebase)
    ctl = EditController(doc)
    view = TimelineView(model, doc, audio=session.dub_audio_samples, rate=session.dub_rate,
                        words=session.words, phones=session.phones, synchronous=True)
    connect_timeline_edits(view, ctl)
    qtbot.addWidget(view)
    view.resize(900, 400)
    view.show()
    qtbot.waitExposed(view)
    return view, model, ctl, doc


def test_drag_boundary_is_one_snapped_undo_step(qtbot, timeline):
    view, model, ctl, doc = timeline
    previews = []
    view.boundary_previewed.connect(lambda *a: previews.append(a))
    frames = []
    ctl.frames_changed.connect(lambda a, b: frames.append((a, b)))
    plot = view.plots["events"]
    g = view.graphics
    drag(g, view_point(g, plot, 0.8, 0.5), view_point(g, plot, 0.913, 0.5), steps=6)
    e = doc.event("a")
    assert e.end == pytest.approx(0.92)  # snapped to frame 23 at 25 fps
    assert e.status is EventStatus.EDITED
    assert len(previews) >= 6
    assert ctl.stack.count() == 1
    assert frames and frames[0][0] <= 15 and frames[0][1] >= 23
    ctl.stack.undo()
    assert doc.event("a").end == pytest.approx(0.8)
    assert view.boundary("a", "end").value() == pytest.approx(0.8)


def test_drag_is_clamped_by_the_next_event(qtbot, timeline):
    view, model, ctl, doc = timeline
    g, plot = view.graphics, view.plots["events"]
    drag(g, view_point(g, plot, 0.8, 0.5), view_point(g, plot, 2.5, 0.5))
    assert doc.event("a").end == pytest.approx(1.6)  # next event starts at 1.6
    drag(g, view_point(g, plot, 0.6, 0.5), view_point(g, plot, 1.7, 0.5))
    assert doc.event("a").start == pytest.approx(1.6 - 0.04)  # one frame before its end
    assert ctl.stack.count() == 2


def test_two_drags_of_one_boundary_are_two_undo_steps(qtbot, timeline):
    view, model, ctl, doc = timeline
    g, plot = view.graphics, view.plots["events"]
    drag(g, view_point(g, plot, 0.8, 0.5), view_point(g, plot, 0.88, 0.5))
    drag(g, view_point(g, plot, 0.88, 0.5), view_point(g, plot, 1.0, 0.5))
    assert doc.event("a").end == pytest.approx(1.0) and ctl.stack.count() == 2
    ctl.stack.undo()
    assert doc.event("a").end == pytest.approx(0.88)
    ctl.stack.undo()
    assert doc.event("a").end == pytest.approx(0.8)


def test_double_click_adds_and_keys_edit(qtbot, timeline):
    view, model, ctl, doc = timeline
    g, plot = view.graphics, view.plots["events"]
    click(g, view_point(g, plot, 2.4, 0.5), double=True)
    added = [e for e in doc.events if e.source is EventSource.MANUAL]
    assert len(added) == 1 and added[0].start < 2.4 < added[0].end
    assert ctl.stack.count() == 1
    # click the event to select it, then edit with keys
    click(g, view_point(g, plot, 0.7, 0.3))
    assert model.selected_event == "a"
    view.setFocus()
    for key in (Qt.Key.Key_K, Qt.Key.Key_J, Qt.Key.Key_L):   # an NLE user's stop and shuttle keys
        qtbot.keyClick(view, key)
    assert doc.event("a").kind is EventKind.BILABIAL and ctl.stack.count() == 1
    qtbot.keyClick(view, Qt.Key.Key_2, Qt.KeyboardModifier.AltModifier)
    assert doc.event("a").kind is EventKind.LABIODENTAL
    qtbot.keyClick(view, Qt.Key.Key_V)
    assert doc.event("a").status is EventStatus.VERIFIED
    qtbot.keyClick(view, Qt.Key.Key_V)
    assert doc.event("a").status is EventStatus.EDITED
    qtbot.keyClick(view, Qt.Key.Key_V)
    model.set_playhead(0.7)
    qtbot.keyClick(view, Qt.Key.Key_S)
    assert len(doc.events) == 4
    qtbot.keyClick(view, Qt.Key.Key_M)
    assert len(doc.events) == 3 and doc.event("a").end == pytest.approx(0.8)
    qtbot.keyClick(view, Qt.Key.Key_Delete)
    assert "a" not in [e.id for e in doc.events]
    assert ctl.stack.count() == 8
    while ctl.stack.canUndo():
        ctl.stack.undo()
    assert [e.id for e in doc.events] == ["a", "b"] and doc.event("a").kind is EventKind.BILABIAL
    assert set(view.event_items) == {"a", "b"}


def test_next_unverified_and_play_requests(qtbot, timeline):
    view, model, ctl, doc = timeline
    assert view.next_unverified() == "a"
    assert model.playhead == pytest.approx(0.6)
    assert view.next_unverified() == "b"
    played = []
    view.play_range_requested.connect(lambda a, b: played.append((a, b)))
    view.setFocus()
    qtbot.keyClick(view, Qt.Key.Key_P)
    assert played == [(1.6, 1.8)]
    g, plot = view.graphics, view.plots["events"]
    click(g, view_point(g, plot, 0.8, 0.5))  # a boundary
    qtbot.keyClick(view, Qt.Key.Key_B)
    assert played[-1] == pytest.approx((0.55, 1.05))


def test_b_plays_around_the_boundary_last_dragged_and_forgets_a_deleted_one(qtbot, timeline):
    from vdub_studio.core.commands import DeleteEventCommand

    view, model, ctl, doc = timeline
    played = []
    view.play_range_requested.connect(lambda a, b: played.append((a, b)))
    g, plot = view.graphics, view.plots["events"]
    click(g, view_point(g, plot, 0.8, 0.5))                                    # a's end clicked
    drag(g, view_point(g, plot, 1.6, 0.5), view_point(g, plot, 1.5, 0.5))    # then b's start dragged
    t = doc.event("b").start
    assert 1.45 < t < 1.56                                                     # snapped to a frame
    view.setFocus()
    qtbot.keyClick(view, Qt.Key.Key_B)
    assert played[-1] == pytest.approx((t - 0.25, t + 0.25))
    ctl.stack.undo()                                                           # B follows the boundary
    qtbot.keyClick(view, Qt.Key.Key_B)
    assert played[-1] == pytest.approx((1.35, 1.85))
    ctl.push(DeleteEventCommand("b"))
    n = len(played)
    qtbot.keyClick(view, Qt.Key.Key_B)
    assert len(played) == n and view.last_boundary is None


def test_window_follows_model_and_zoom(qtbot, timeline):
    view, model, ctl, doc = timeline
    model.set_window(1.0, 2.0)
    rng = view.plots["phones"].getViewBox().viewRange()[0]
    assert rng == pytest.approx([1.0, 2.0], abs=1e-6)
    view.plots["events"].getViewBox().setXRange(0.5, 1.0, padding=0)
    assert model.window == pytest.approx((0.5, 1.0), abs=1e-6)
    model.zoom(0.5, centre=0.75)
    assert model.window == pytest.approx((0.625, 0.875), abs=1e-6)
    # the spectrogram of the visible window was computed
    assert view.spec_item.image is not None


def test_spectrogram_stale_results_are_dropped(qtbot, session):
    loader = SpectrogramLoader(session.dub_audio_samples, session.dub_rate, synchronous=False)
    got = []
    loader.spectrogram_ready.connect(got.append)
    loader.request(0.0, 3.0)
    last = loader.request(1.0, 2.0)
    qtbot.waitUntil(lambda: bool(got or loader.dropped), timeout=10000)
    from PySide6.QtCore import QThreadPool

    QThreadPool.globalInstance().waitForDone(10000)
    qtbot.wait(50)
    assert [r.request_id for r in got] == [last]
    assert got[0].t0 == pytest.approx(1.0)
    r = compute_spectrogram(session.dub_audio_samples, session.dub_rate, 0.0, 1.0)
    assert r.db.ndim == 2 and r.db.shape[0] > 100


def test_drag_on_the_waveform_selects_a_span(qtbot, timeline):
    view, model, ctl, doc = timeline
    g, plot = view.graphics, view.plots["waveform"]
    window = model.window
    drag(g, view_point(g, plot, 1.0, 0.0), view_point(g, plot, 1.5, 0.0))
    a, b = model.selection
    assert a == pytest.approx(1.0, abs=0.02) and b == pytest.approx(1.5, abs=0.02)
    assert model.window == window                       # selecting does not pan
    assert view.selection_region.getRegion() == pytest.approx((a, b))
    assert ctl.stack.count() == 0                       # and is no edit


def test_edited_event_is_updated_in_place(qtbot, timeline):
    view, model, ctl, doc = timeline
    item = view.event_items["a"]
    n_items = len(view.plots["events"].items)
    from vdub_studio.core.commands import MoveBoundaryCommand, SetEventKindCommand

    ctl.push(MoveBoundaryCommand("a", "end", 0.92))
    ctl.push(SetEventKindCommand("a", EventKind.LABIODENTAL))
    assert view.event_items["a"] is item  # no item churn on the GUI thread
    assert len(view.plots["events"].items) == n_items
    assert item.end == pytest.approx(0.92) and item.boundingRect().right() == pytest.approx(0.92)
    assert item.label.startswith("lab") and item._base == KIND_COLOURS[EventKind.LABIODENTAL]
    assert view.boundary("a", "end").value() == pytest.approx(0.92)
    ctl.stack.undo()
    ctl.stack.undo()
    assert view.event_items["a"] is item and item.end == pytest.approx(0.8)


def test_word_and_phone_tiers_are_one_item_each(qtbot, timeline):
    view, *_ = timeline
    for tier in ("words", "phones"):
        plot = view.plots[tier]
        assert sum(isinstance(i, SegmentTierItem) for i in plot.items) == 1
        assert len(view.tier_items[tier].segments) == sum(1 for s in getattr(view, tier) if s[2])
    phones = view.tier_items["phones"]
    assert len(phones.segments) == 3
    a, b, _ = phones.segments[1]
    assert list(phones.visible((a + b) / 2, (a + b) / 2)) == [1]
    assert list(phones.visible(b + 1e-3, b + 2e-3)) == [2]
    assert list(phones.visible(-10.0, 1e9)) == list(range(len(phones.segments)))


def _ink_columns(label: str, width_px: int) -> tuple[int, int]:
    """Paint one labelled interval of ``width_px`` pixels into an image; the columns that got ink."""
    import numpy as np
    from PySide6.QtCore import QRectF
    from PySide6.QtGui import QColor, QImage, QPainter, QTransform

    img = QImage(300, 30, QImage.Format.Format_ARGB32)
    img.fill(QColor(0, 0, 0))
    p = QPainter(img)
    # data x in [0, 1] maps to pixels [100, 100 + width_px]: a zoomed timeline
    p.setTransform(QTransform(width_px, 0, 0, 30, 100, 0))
    paint_label(p, QRectF(0.0, 0.0, 1.0, 1.0), label, QFont(), QColor(255, 255, 255))
    p.end()
    ptr = img.constBits()
    arr = np.frombuffer(ptr, dtype=np.uint8).reshape(30, img.bytesPerLine())[:, :300 * 4].reshape(30, 300, 4)
    cols = np.flatnonzero(arr[..., :3].max(axis=(0, 2)) > 40)
    return (int(cols.min()), int(cols.max())) if cols.size else (-1, -1)


def test_labels_stay_inside_their_interval(qapp):
    lo, hi = _ink_columns("a rather long label [ali]", 40)
    assert lo >= 100 and 0 <= hi <= 140        # elided, not spilled into the neighbours
    wide = _ink_columns("a rather long label [ali]", 190)
    assert wide[1] - wide[0] > 60             # with room the whole label shows
    assert _ink_columns("P [ali]", 4) == (-1, -1)  # a sliver shows no text at all


def test_spectrogram_image_is_levelled_in_the_worker(session):
    r = compute_spectrogram(session.dub_audio_samples, session.dub_rate, 0.0, 1.0)
    import numpy as np

    assert r.image.dtype == np.uint8 and r.image.shape == r.db.shape
    loudest = np.unravel_index(np.argmax(r.db), r.db.shape)
    assert r.image[loudest] == 255
    assert r.image[r.db < r.db.max() - 60.0].max(initial=0) == 0
