"""Playback: one clock drives the playhead, with or without an audio device.

The clock is wall time scaled by the speed. When an output device exists the
dubbed audio is started at the same position through ``sounddevice``; with
no device (a server, CI) playback still runs, silently, on the same clock.
At 0.5x and 0.25x the audio is not played (pitch-shifted speech helps no one).
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
from PySide6.QtCore import QObject, QTimer, Signal

from vdub_studio.gui.timeline.model import TimeSelectionModel

SPEEDS = (1.0, 0.5, 0.25)


class PlaybackClock:
    """Seconds on the timeline since ``start(position)``, at ``speed``; ``now`` is injectable for tests."""

    def __init__(self, now: Callable[[], float] = time.monotonic) -> None:
        self._now = now
        self._t0 = 0.0
        self._pos0 = 0.0
        self.speed = 1.0
        self.running = False

    def start(self, position: float, speed: float = 1.0) -> None:
        self._t0, self._pos0, self.speed, self.running = self._now(), position, speed, True

    def stop(self) -> float:
        pos = self.position()
        self.running = False
        self._pos0 = pos
        return pos

    def position(self) -> float:
        if not self.running:
            return self._pos0
        return self._pos0 + (self._now() - self._t0) * self.speed


class AudioOut:
    """The dub through sounddevice, or nothing when no output device exists."""

    def __init__(self, samples: np.ndarray | None, rate: int, *, enabled: bool = True) -> None:
        self.samples = None if samples is None else np.asarray(samples, dtype=np.float32)
        self.rate = int(rate)
        self.available = False
        self._sd = None
        if enabled and self.samples is not None and len(self.samples):
            try:
                import sounddevice as sd

                sd.query_devices(kind="output")
                self._sd, self.available = sd, True
            except Exception:  # no PortAudio, no device: play silently
                self.available = False

    def play(self, start: float, end: float | None) -> None:
        if not self.available:
            return
        a = int(start * self.rate)
        b = len(self.samples) if end is None else int(end * self.rate)
        try:
            self._sd.play(self.samples[a:b], self.rate)
        except Exception:
            self.available = False

    def stop(self) -> None:
        if self.available:
            try:
                self._sd.stop()
            except Exception:
                self.available = False


class Transport(QObject):
    """Play/pause, frame steps, loops and slow motion on the shared time model."""

    playing_changed = Signal(bool)
    speed_changed = Signal(float)

    def __init__(self, model: TimeSelectionModel, *, audio: np.ndarray | None = None, rate: int = 16000,
                 audio_enabled: bool = True, clock: PlaybackClock | None = None,
                 parent: QObject | None = None) -> None:
        super().__init__(parent)
        self.model = model
        self.clock = clock or PlaybackClock()
        self.audio = AudioOut(audio, rate, enabled=audio_enabled)
        self.speed = 1.0
        self.loop = False
        self.range: tuple[float, float] | None = None
        self.timer = QTimer(self)
        self.timer.setInterval(max(int(1000 / max(model.fps, 1) / 2), 5))
        self.timer.timeout.connect(self.tick)

    @property
    def playing(self) -> bool:
        return self.clock.running

    def set_speed(self, speed: float) -> None:
        """1, 0.5 or 0.25 times real time."""
        if speed not in SPEEDS:
            raise ValueError(f"speed must be one of {SPEEDS}, got {speed}")
        was = self.playing
        if was:
            self.pause()
        self.speed = speed
        self.speed_changed.emit(speed)
        if was:
            self.play()

    def play(self, start: float | None = None, end: float | None = None) -> None:
        """Play from ``start`` (default: the playhead) to ``end`` (default: the shot end or the loop)."""
        if self.loop and start is None:
            a, b = self.model.selection
            if b > a:
                self.range = (a, b)
                if not a <= self.model.playhead < b:
                    self.model.set_playhead(a)
        elif end is not None:
            self.range = (start if start is not None else self.model.playhead, end)
        else:
            self.range = None
        pos = self.model.playhead if start is None else start
        if pos >= self.model.duration - 1e-6:
            pos = 0.0
        self.model.set_playhead(pos)
        self.clock.start(pos, self.speed)
        if self.speed == 1.0:
            self.audio.play(pos, self.range[1] if self.range else None)
        self.timer.start()
        self.playing_changed.emit(True)

    def pause(self) -> None:
        if not self.playing:
            return
        self.clock.stop()
        self.audio.stop()
        self.timer.stop()
        self.playing_changed.emit(False)

    def toggle(self) -> None:
        """Space."""
        self.pause() if self.playing else self.play()

    def play_range(self, start: float, end: float) -> None:
        """Play ``[start, end]`` once (a selection, or 500 ms around a boundary)."""
        self.pause()
        self.play(start, end)

    def step(self, frames: int) -> None:
        """Left/Right (Shift: 10 frames); stops playback first."""
        self.pause()
        self.model.step(frames)

    def tick(self) -> None:
        """Move the playhead to the clock; stop or loop at the end of the range."""
        pos = self.clock.position()
        end = self.range[1] if self.range else self.model.duration
        if pos >= end:
            if self.loop and self.range:
                self.model.set_playhead(self.range[0])
                self.clock.start(self.range[0], self.speed)
                if self.speed == 1.0:
                    self.audio.play(self.range[0], self.range[1])
                return
            self.model.set_playhead(min(end, self.model.duration))
            self.pause()
            return
        self.model.set_playhead(pos)
