"""Playback: one clock drives the playhead: the sound card's when the dub plays, else the wall's.

J/K/L shuttle as in an NLE: L plays forward, J backward, and pressing the same
key again doubles the speed (up to 8x); K stops. At 1x forward with an output
device the playhead follows the sample being heard (``AudioOut.position``),
so the picture cannot drift from the sound; otherwise the clock is wall time
scaled by the speed (negative backward). When an output device exists the
dubbed audio is started at the same position through ``sounddevice``; with
no device (a server, CI) playback still runs, silently, on the same clock.
At 0.5x and 0.25x the audio is not played (pitch-shifted speech helps no one).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

import numpy as np
from PySide6.QtCore import QObject, QTimer, Signal

from vdub_studio.gui.timeline.model import TimeSelectionModel

SPEEDS = (1.0, 0.5, 0.25)
#: J/L shuttle speeds: each further press of the same key plays faster (an NLE's 1x, 2x, 4x, 8x).
SHUTTLE_SPEEDS = (1.0, 2.0, 4.0, 8.0)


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

    def hold(self, position: float) -> None:
        """While stopped: stand at ``position`` (where the sound was when playback stopped)."""
        self._pos0 = position

    def position(self) -> float:
        if not self.running:
            return self._pos0
        return self._pos0 + (self._now() - self._t0) * self.speed


class AudioOut:
    """The dub through a sounddevice ``OutputStream``, whose clock the picture follows; or nothing.

    The stream's callback copies the next block of samples and notes when its
    first sample reaches the output (PortAudio's ``outputBufferDacTime``), so
    :meth:`position` says which sample is being heard now. With no output
    device (a server, CI) ``available`` is False and playback runs on the wall
    clock, silently.
    """

    def __init__(self, samples: np.ndarray | None, rate: int, *, enabled: bool = True) -> None:
        self.samples = None if samples is None else np.asarray(samples, dtype=np.float32)
        self.rate = int(rate)
        self.available = False
        self._sd = None
        self._stream = None
        self._lock = threading.Lock()
        self._next = 0                 #: the next sample the callback copies
        self._end = 0
        self._anchor: tuple[float, int] | None = None   #: (DAC time of a block's first sample, its index)
        if enabled and self.samples is not None and len(self.samples):
            try:   # imported here: a missing PortAudio raises on import, and then playback is silent
                import sounddevice as sd

                sd.query_devices(kind="output")
                self._sd, self.available = sd, True
            except Exception:  # no PortAudio, no device: play silently
                self.available = False

    def _callback(self, outdata, frames, time_info, status) -> None:
        with self._lock:
            i = self._next
            n = max(min(frames, self._end - i), 0)
            outdata[:n, 0] = self.samples[i:i + n]
            outdata[n:] = 0.0
            self._next = i + n
            self._anchor = (float(time_info.outputBufferDacTime), i)
        if n < frames:
            raise self._sd.CallbackStop()

    def play(self, start: float, end: float | None) -> None:
        """Start the sound at ``start`` seconds (to ``end``, default the end of the dub)."""
        if not self.available:
            return
        self.stop()
        a = min(max(int(round(start * self.rate)), 0), len(self.samples))
        b = len(self.samples) if end is None else min(int(round(end * self.rate)), len(self.samples))
        with self._lock:
            self._next, self._end, self._anchor = a, b, None
        try:
            self._stream = self._sd.OutputStream(samplerate=self.rate, channels=1, dtype="float32",
                                                 callback=self._callback, latency="low")
            self._stream.start()
        except Exception:  # the device went away: play silently from now on
            self._stream = None
            self.available = False

    def position(self) -> float | None:
        """Seconds of the dub being heard now (None: no sound running, or no block out yet)."""
        stream = self._stream
        if stream is None:
            return None
        with self._lock:
            anchor = self._anchor
        if anchor is None:
            return None
        try:
            now = float(stream.time)
        except Exception:
            return None
        dac, index = anchor
        return max(index + (now - dac) * self.rate, 0.0) / self.rate

    @property
    def running(self) -> bool:
        """Whether the sound is playing (the stream is active)."""
        stream = self._stream
        return stream is not None and bool(getattr(stream, "active", False))

    def stop(self) -> None:
        stream, self._stream = self._stream, None
        if stream is not None:
            try:
                stream.abort()
                stream.close()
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

    @property
    def direction(self) -> int:
        """1 playing forward, -1 backward, 0 stopped."""
        return 0 if not self.playing else (1 if self.clock.speed > 0 else -1)

    def shuttle(self, direction: int) -> None:
        """L (``direction`` 1) or J (-1): play that way; again the same way: faster."""
        if direction not in (1, -1):
            raise ValueError(f"direction must be 1 or -1, got {direction}")
        if self.direction == direction:
            now = abs(self.clock.speed)
            faster = [s for s in SHUTTLE_SPEEDS if s > now + 1e-9]
            speed = faster[0] if faster else SHUTTLE_SPEEDS[-1]
        else:
            speed = 1.0
        self.pause()
        self.speed = speed
        self.speed_changed.emit(speed * direction)
        if direction > 0:
            self.play()
            return
        self.range = None
        pos = self.model.playhead
        if pos <= 1e-9:
            pos = self.model.last_frame_start
            self.model.set_playhead(pos)
        self.clock.start(pos, -speed)
        self.timer.start()
        self.playing_changed.emit(True)

    def play_marked(self) -> bool:
        """Play from the in mark to the out mark (either may be missing: the shot's end stands in)."""
        rng = self.model.marked_range()
        if rng is None:
            return False
        self.play_range(*rng)
        return True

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
        if pos >= self.model.last_frame_start - 1e-6 and start is None:
            pos = 0.0     # at the last frame: play from the start, as an NLE does
        self.model.set_playhead(pos)
        self.clock.start(pos, self.speed)
        if self.speed == 1.0:
            self.audio.play(pos, self.range[1] if self.range else None)
        self.timer.start()
        self.playing_changed.emit(True)

    @property
    def clock_source(self) -> str:
        """"sound" while the picture follows the sound card, else "wall"."""
        return "sound" if self.audio.position() is not None else "wall"

    def position(self) -> float:
        """Where playback is now: the sound being heard when there is sound, else the wall clock."""
        heard = self.audio.position() if self.clock.speed == 1.0 else None
        return self.clock.position() if heard is None else heard

    def pause(self) -> None:
        if not self.playing:
            return
        pos = self.position()
        self.clock.stop()
        self.clock.hold(pos)
        self.audio.stop()
        self.timer.stop()
        self.playing_changed.emit(False)

    def toggle(self) -> None:
        """Space: pause, or play forward (at the menu speed; a shuttle's 2x-8x falls back to 1x)."""
        if self.playing:
            self.pause()
            return
        if self.speed not in SPEEDS:
            self.speed = 1.0
            self.speed_changed.emit(1.0)
        self.play()

    def play_range(self, start: float, end: float) -> None:
        """Play ``[start, end]`` once (a selection, or 500 ms around a boundary)."""
        self.pause()
        self.play(start, end)

    def step(self, frames: int) -> None:
        """Left/Right (Shift: 10 frames); stops playback first."""
        self.pause()
        self.model.step(frames)

    def tick(self) -> None:
        """Move the playhead to the clock (the sound's when it plays); stop or loop at the end of the range."""
        pos = self.position()
        if self.clock.speed < 0:
            if pos <= 0.0:
                self.model.set_playhead(0.0)
                self.pause()
            else:
                self.model.set_playhead(pos)
            return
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
