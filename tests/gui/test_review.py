"""Review area, latest-wins previews and the transport."""

from __future__ import annotations

import numpy as np
import pytest

from vdub_studio.core.commands import MoveBoundaryCommand
from vdub_studio.gui.review import PlaybackClock, PreviewService, ReviewView, Transport
from vdub_studio.gui.review.viewers import difference, wipe
from vdub_studio.gui.timeline import TimeSelectionModel
from vdub_studio.gui.undo import EditController


def test_preview_sync_and_invalidation_rerenders_affected_frame(qtbot, session):
    model = TimeSelectionModel(session.timebase)
    svc = PreviewService(session, synchronous=True)
    view = ReviewView(session, svc, model)
    qtbot.addWidget(view)
    ctl = EditController(session.document, session=session)
    ctl.frames_changed.connect(svc.invalidate)
    model.set_frame(21)  # 0.84 s: after event a (0.6-0.8)
    assert view.last is not None and view.last.frame == 21
    before = view.last.composite.copy()
    assert (before[20:30, 20:44] != 0).any()
    ctl.push(MoveBoundaryCommand("a", "end", 0.88))
    assert view.last.frame == 21 and (view.last.composite[20:30, 20:44] == 0).all()
    assert session.invalidated and 21 in session.invalidated[-1]
    ctl.stack.undo()
    assert np.array_equal(view.last.composite, before)
    assert not view.last.composite.flags.writeable


def test_preview_async_latest_wins(qtbot, session):
    svc = PreviewService(session, neighbours=2)
    got = []
    svc.frame_ready.connect(got.append)
    for f in range(10):
        svc.request(f)
    svc.wait()
    from PySide6.QtCore import QThreadPool

    QThreadPool.globalInstance().waitForDone(5000)
    qtbot.wait(20)
    assert got and got[-1].frame == 9
    assert all(r.frame in (0, 9) for r in got)  # the intermediate requests were superseded
    assert 9 in svc.cache and 10 in svc.cache   # neighbour prefetched after the current frame
    assert session.rendered.index(9) < session.rendered.index(10)


def test_layout_modes(qtbot, session):
    model = TimeSelectionModel(session.timebase)
    svc = PreviewService(session, synchronous=True)
    view = ReviewView(session, svc, model)
    qtbot.addWidget(view)
    view.show()
    model.set_frame(17)  # inside event a: closed
    r = view.last
    assert view.panels["composite"].badge.text() == "CLOSED"
    view.set_mode("ab")
    assert view.panels["target"].isHidden() and np.array_equal(view.main_image(), r.composite)
    view.flip()
    assert np.array_equal(view.main_image(), r.target)
    view.set_mode("difference")
    assert view.main_image()[25, 30].max() > 0 and view.main_image()[5, 5].max() == 0
    view.set_mode("wipe")
    view.set_wipe(0.5)
    img = view.main_image()
    assert np.array_equal(img[:, :10], r.target[:, :10]) and np.array_equal(img[:, 40:], r.composite[:, 40:])
    with pytest.raises(ValueError, match="layout"):
        view.set_mode("nope")


def test_wipe_and_difference_helpers():
    a = np.zeros((4, 10, 3), np.uint8)
    b = np.full((4, 10, 3), 10, np.uint8)
    w = wipe(a, b, 0.3)
    assert (w[:, :3] == 0).all() and (w[:, 3] == 255).all() and (w[:, 4:] == 10).all()
    assert (difference(a, b) == 40).all()


class FakeTime:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


def test_transport_clock_steps_loops_and_speeds(qtbot, session):
    model = TimeSelectionModel(session.timebase)
    now = FakeTime()
    tr = Transport(model, audio=session.dub_audio_samples, rate=session.dub_rate, audio_enabled=False,
                   clock=PlaybackClock(now))
    assert not tr.audio.available
    tr.step(10)
    assert model.frame == 10
    tr.step(-1)
    assert model.frame == 9
    tr.play()
    now.t += 0.4
    tr.tick()
    assert model.playhead == pytest.approx(0.36 + 0.4)
    tr.set_speed(0.25)
    now.t += 0.4
    tr.tick()
    assert model.playhead == pytest.approx(0.76 + 0.1)
    tr.toggle()
    assert not tr.playing
    # loop the selection
    tr.set_speed(1.0)
    model.set_selection(1.0, 1.2)
    tr.loop = True
    tr.play()
    assert model.playhead == pytest.approx(1.0)
    now.t += 0.25
    tr.tick()
    assert model.playhead == pytest.approx(1.0) and tr.playing
    tr.loop = False
    tr.play_range(2.0, 2.5)
    now.t += 1.0
    tr.tick()
    assert not tr.playing and model.playhead == pytest.approx(2.5)
    with pytest.raises(ValueError):
        tr.set_speed(2.0)


def test_overlays_draw_landmarks_mesh_and_mask(qtbot, session):
    from types import SimpleNamespace

    n = session.timebase.n_frames
    lm = np.zeros((n, 478, 3), np.float32)
    lm[:, :, 0] = np.arange(478) % 60
    lm[:, :, 1] = np.arange(478) % 40
    session.target_track = SimpleNamespace(n_frames=n, valid=np.ones(n, bool), landmarks=lm)
    model = TimeSelectionModel(session.timebase)
    svc = PreviewService(session, synchronous=True)
    view = ReviewView(session, svc, model)
    qtbot.addWidget(view)
    view.edges = np.array([[0, 1], [1, 2]])
    view.mask_weights = np.linspace(0, 1, 468)
    model.set_frame(3)
    for name in ("landmarks", "mesh", "mask"):
        view.set_overlay(name, True)
    comp = view.panels["composite"]
    assert len(comp.landmarks.data) == 478
    assert len(comp.wire.getData()[0]) == 4
    assert 0 < len(comp.mask.data) < 468
    view.set_overlay("mask", False)
    assert len(comp.mask.data) == 0
    with pytest.raises(ValueError, match="overlay"):
        view.set_overlay("nope", True)


class _Gate:
    """Makes a session's composite_frame wait, so a test can act while a frame renders."""

    def __init__(self, session):
        import threading

        self.started, self.release = threading.Event(), threading.Event()
        self._render = session.composite_frame
        session.composite_frame = self

    def __call__(self, t, *, cancel=None, doc=None):
        self.started.set()
        assert self.release.wait(5.0)
        return self._render(t, cancel=cancel, doc=doc)


def _settle(qtbot, svc):
    from PySide6.QtCore import QThreadPool

    svc.wait()
    QThreadPool.globalInstance().waitForDone(5000)
    qtbot.wait(20)
    svc.wait()


def test_edit_elsewhere_keeps_the_frame_being_rendered(qtbot, session):
    """request(50), invalidate(0, 10) while it renders: frame 50 is still delivered."""
    svc = PreviewService(session, neighbours=0)
    got = []
    svc.frame_ready.connect(got.append)
    gate = _Gate(session)
    svc.request(50)
    assert gate.started.wait(5.0)
    svc.invalidate(0, 10)
    gate.release.set()
    _settle(qtbot, svc)
    assert [r.frame for r in got] == [50] and 50 in svc.cache and svc.dropped == 0


def test_edit_of_the_frame_being_rendered_delivers_a_fresh_render(qtbot, session):
    svc = PreviewService(session, neighbours=0)
    got = []
    svc.frame_ready.connect(got.append)
    gate = _Gate(session)
    svc.request(21)
    assert gate.started.wait(5.0)
    ctl = EditController(session.document, session=session)
    ctl.frames_changed.connect(svc.invalidate)
    ctl.push(MoveBoundaryCommand("a", "end", 0.88))
    gate.release.set()
    _settle(qtbot, svc)
    assert got and got[-1].frame == 21 and (got[-1].composite[20:30, 20:44] == 0).all()
    assert all((r.composite[20:30, 20:44] == 0).all() for r in got)   # the stale render never shown
    assert session.rendered.count(21) == 2


def test_playhead_within_one_frame_asks_for_one_preview(qtbot, session):
    model = TimeSelectionModel(session.timebase)
    svc = PreviewService(session, synchronous=True)
    asked = []
    original = svc.request
    svc.request = lambda f: asked.append(f) or original(f)
    view = ReviewView(session, svc, model)
    qtbot.addWidget(view)
    model.set_frame(10)
    for dt in (0.005, 0.01, 0.02, 0.03):          # the transport's ticks inside frame 10 (40 ms)
        model.set_playhead(10 / 25 + dt)
    assert asked == [10] and view.last.frame == 10
    model.set_frame(11)
    assert asked == [10, 11]


def test_hidden_mesh_view_skips_playhead_redraws(qtbot, session):
    from vdub_studio.gui.mesh_view import MeshView

    tri = np.array([[0, 1, 2]])
    model = TimeSelectionModel(session.timebase)
    view = MeshView(session, model, triangles=tri)
    qtbot.addWidget(view)
    drawn = []
    original = view.meshes
    view.meshes = lambda f: drawn.append(f) or original(f)
    model.set_frame(5)                               # hidden (a tab behind another): nothing drawn
    assert drawn == []
    view.show()
    qtbot.waitExposed(view)
    assert drawn == [5]                              # drawn when it shows
    model.set_playhead(5 / 25 + 0.01)                # same frame: not drawn again
    model.set_frame(6)
    assert drawn == [5, 6]
