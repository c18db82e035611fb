"""The export's background threads stop at once when the run fails or is cancelled (bench ui ``cancel_ms``)."""

from __future__ import annotations

import threading
import time

import pytest

from vdub_studio.core.errors import Cancelled
from vdub_studio.pipeline.streams import BackgroundSink, prefetch


def test_a_cancelled_sink_drops_what_is_queued_instead_of_consuming_it():
    consumed, busy = [], threading.Event()

    def slow(x):
        busy.set()
        time.sleep(0.1)            # an encoder's frame
        consumed.append(x)

    with pytest.raises(Cancelled):
        with BackgroundSink(slow, depth=4) as sink:
            for k in range(5):
                sink.put(k)
            assert busy.wait(5)
            raise Cancelled()
    # the frame being encoded finishes; the four queued behind it are thrown away, not encoded
    assert consumed in ([0], [0, 1])


def test_a_sink_that_ends_normally_consumes_everything():
    consumed = []
    with BackgroundSink(consumed.append, depth=2) as sink:
        for k in range(6):
            sink.put(k)
    assert consumed == list(range(6))


def test_closing_a_prefetch_stops_its_thread_at_once():
    def frames():
        k = 0
        while True:
            yield k
            k += 1

    it = prefetch(frames(), depth=2)
    assert next(it) == 0
    time.sleep(0.05)               # the thread fills the queue and blocks in its put
    before = {t.ident for t in threading.enumerate() if t.name == "vdub-prefetch"}
    it.close()                     # frees the blocked put, so the thread sees the stop without its timeout
    assert not before & {t.ident for t in threading.enumerate() if t.name == "vdub-prefetch"}
