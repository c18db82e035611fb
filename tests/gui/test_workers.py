"""Background workers run their threads at a lower priority than the GUI thread."""

from __future__ import annotations

import os
import sys
import threading

import pytest

from vdub_studio.gui.workers import BACKGROUND_NICE, background_worker, lower_priority

linux_only = pytest.mark.skipif(sys.platform != "linux", reason="per-thread nice values are a Linux feature")


def _nice() -> int:
    return os.getpriority(os.PRIO_PROCESS, threading.get_native_id())


@linux_only
def test_function_worker_thread_is_niced_and_gui_thread_is_not(qtbot):
    before = _nice()
    got = []
    w = background_worker(lambda x: (x * 2, _nice(), threading.get_native_id()), 21, _ignore_errors=True)
    w.returned.connect(got.append)
    with qtbot.waitSignal(w.finished, timeout=5000):
        w.start()
    value, nice, tid = got[0]
    assert value == 42
    assert nice >= BACKGROUND_NICE
    assert tid != threading.get_native_id()
    assert _nice() == before  # the caller (GUI thread) keeps its priority


@linux_only
def test_generator_worker_stays_a_generator(qtbot):
    def gen(n):
        for i in range(n):
            yield i, _nice()
        return "done"

    items, ret = [], []
    w = background_worker(gen, 3, _ignore_errors=True)
    w.yielded.connect(items.append)
    w.returned.connect(ret.append)
    with qtbot.waitSignal(w.finished, timeout=5000):
        w.start()
    assert [i for i, _ in items] == [0, 1, 2]
    assert all(n >= BACKGROUND_NICE for _, n in items)
    assert ret == ["done"]


@linux_only
def test_lower_priority_never_raises_priority():
    result = {}

    def body():
        os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), BACKGROUND_NICE + 3)
        result["ok"] = lower_priority()
        result["nice"] = _nice()

    t = threading.Thread(target=body)
    t.start()
    t.join()
    assert result == {"ok": True, "nice": BACKGROUND_NICE + 3}


@linux_only
def test_preview_renders_keep_normal_priority_after_niced_work(qtbot, session):
    """Previews run on their own pool, never on a thread that background work has niced."""
    from PySide6.QtCore import QThreadPool

    from vdub_studio.gui.review import PreviewService

    # nice every thread of the global pool first
    for _ in range(QThreadPool.globalInstance().maxThreadCount()):
        w = background_worker(lambda: None, _ignore_errors=True)
        with qtbot.waitSignal(w.finished, timeout=5000):
            w.start()
    seen = []
    original = session.composite_frame

    def spying(t, **kw):
        seen.append(_nice())
        return original(t, **kw)

    session.composite_frame = spying
    svc = PreviewService(session, neighbours=1)
    got = []
    svc.frame_ready.connect(got.append)
    svc.request(3)
    qtbot.waitUntil(lambda: bool(got), timeout=5000)
    svc.wait()
    assert got[0].frame == 3
    assert seen and all(n == _nice() for n in seen)   # the GUI thread's own priority
