"""Playback with sound: the picture follows the sound card's clock (a real PulseAudio null sink)."""

from __future__ import annotations

import statistics
import time

import pytest

from vdub_studio.gui.review import PreviewService, ReviewView, Transport
from vdub_studio.gui.timeline import TimeSelectionModel


def test_the_picture_follows_the_sound(qtbot, session, null_sink):
    model = TimeSelectionModel(session.timebase)
    tr = Transport(model, audio=session.dub_audio_samples, rate=session.dub_rate, audio_enabled=True)
    view = ReviewView(session, PreviewService(session, synchronous=True), model)
    qtbot.addWidget(view)
    assert tr.audio.available
    fps = float(session.timebase.fps)
    offsets = []

    def shown(r):
        heard = tr.audio.position()
        if heard is not None and tr.playing:
            offsets.append(heard - (session.timebase.time_of(r.frame) + 0.5 / fps))

    view.preview.frame_ready.connect(shown)
    model.set_frame(5)
    start = time.monotonic()
    tr.play()
    qtbot.waitUntil(lambda: tr.clock_source == "sound", timeout=3000)
    began, heard0 = time.monotonic(), tr.audio.position()
    qtbot.wait(1200)
    assert tr.audio.running and tr.clock_source == "sound"
    # the sound card plays at the real rate, and the playhead is where the sound is
    assert tr.audio.position() - heard0 == pytest.approx(time.monotonic() - began, abs=0.15)
    assert model.playhead == pytest.approx(tr.audio.position(), abs=0.05)
    assert 0.2 <= heard0 and model.playhead < 0.2 + (time.monotonic() - start) + 0.05
    tr.pause()
    assert not tr.audio.running and not tr.playing
    stopped = model.playhead
    qtbot.wait(100)
    assert model.playhead == stopped
    assert len(offsets) >= 20
    # A/V offset: the sound heard while a frame is shown lies within one frame of that frame's centre
    assert abs(statistics.median(offsets)) <= 1.0 / fps, offsets


def test_without_a_device_playback_runs_on_the_wall_clock(qtbot, session):
    model = TimeSelectionModel(session.timebase)
    tr = Transport(model, audio=session.dub_audio_samples, rate=session.dub_rate, audio_enabled=False)
    tr.play()
    qtbot.wait(300)
    assert tr.clock_source == "wall" and model.playhead > 0.15
    tr.pause()
