"""The spectrogram tier's background computation.

Only the visible window is analysed (with praat-parselmouth), in a superqt
worker. Each request carries an id; a result whose id is not the latest is
dropped, so fast zooming never paints a stale window.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from PySide6.QtCore import QObject, Signal

from vdub_studio.gui.workers import background_worker

#: Longest window (seconds) worth a spectrogram; beyond it the tier stays empty.
MAX_SPAN_S = 30.0


@dataclass(frozen=True)
class SpectrogramResult:
    """Power in dB, shape (time, frequency), covering ``[t0, t1] x [0, max_hz]``.

    ``image`` is the same grid already mapped to grey levels (the loudest bin
    255, ``range_db`` below it 0) as uint8, made in the worker so the GUI thread
    only hands it to the image item.
    """

    request_id: int
    db: np.ndarray
    t0: float
    t1: float
    max_hz: float
    image: np.ndarray | None = None


def compute_spectrogram(samples: np.ndarray, rate: int, t0: float, t1: float, *, max_hz: float = 5000.0,
                        columns: int = 600, range_db: float = 60.0,
                        request_id: int = 0) -> SpectrogramResult | None:
    """A Praat broadband spectrogram of ``samples[t0:t1]`` (None when the window is empty).

    Praat's display convention: the loudest bin is black and everything
    ``range_db`` or more below it white (the tier's lookup table inverts the
    grey ``image``).
    """
    import parselmouth   # 1.7 s to import on a loaded machine (2026-12-18): paid by the worker, not at start-up

    a, b = max(int(t0 * rate), 0), min(int(np.ceil(t1 * rate)), len(samples))
    if b - a < int(0.02 * rate):
        return None
    snd = parselmouth.Sound(np.asarray(samples[a:b], dtype=np.float64), sampling_frequency=float(rate))
    span = (b - a) / rate
    spec = snd.to_spectrogram(window_length=0.005, maximum_frequency=min(max_hz, rate / 2),
                              time_step=max(span / columns, 0.001), frequency_step=20.0)
    power = np.asarray(spec.values, dtype=np.float64).T
    db = (10.0 * np.log10(np.maximum(power, 1e-12))).astype(np.float32)
    hi = float(db.max())
    image = np.clip((db - (hi - range_db)) * (255.0 / range_db), 0, 255).astype(np.uint8)
    return SpectrogramResult(request_id, db, a / rate, b / rate, float(spec.ymax), image)


class SpectrogramLoader(QObject):
    """Latest-wins spectrogram requests; ``synchronous`` computes inline (tests)."""

    spectrogram_ready = Signal(SpectrogramResult)

    def __init__(self, samples: np.ndarray, rate: int, *, max_hz: float = 5000.0, synchronous: bool = False,
                 parent: QObject | None = None) -> None:
        super().__init__(parent)
        self.samples, self.rate, self.max_hz = samples, int(rate), max_hz
        self.synchronous = synchronous
        self.latest = 0
        self.dropped = 0
        self._workers: set = set()

    def request(self, t0: float, t1: float) -> int:
        """Ask for the window ``[t0, t1]``; returns the request id."""
        self.latest += 1
        rid = self.latest
        if t1 - t0 > MAX_SPAN_S or len(self.samples) == 0:
            return rid
        args = (self.samples, self.rate, t0, t1)
        kw = dict(max_hz=self.max_hz, request_id=rid)
        if self.synchronous:
            self._deliver(compute_spectrogram(*args, **kw))
            return rid
        worker = background_worker(compute_spectrogram, *args, **kw, _ignore_errors=True)
        self._workers.add(worker)
        worker.returned.connect(self._deliver)
        worker.finished.connect(lambda w=worker: self._workers.discard(w))
        worker.start()
        return rid

    def _deliver(self, result: SpectrogramResult | None) -> None:
        if result is None:
            return
        if result.request_id != self.latest:
            self.dropped += 1
            return
        self.spectrogram_ready.emit(result)
