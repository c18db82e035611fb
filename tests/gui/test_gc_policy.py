"""Garbage cycles are collected in the GUI thread, never in a worker (the CI deadlock)."""

from __future__ import annotations

import gc
import threading

from vdub_studio.gui.app import collect_in_gui_thread


class _Cycle:
    """A reference cycle that records the thread that frees it."""

    freed_in: list[str] = []

    def __init__(self) -> None:
        self.me = self

    def __del__(self) -> None:
        _Cycle.freed_in.append(threading.current_thread().name)


def test_worker_allocations_do_not_collect_and_the_gui_thread_does(qtbot, garbage_collected_in_gui_thread):
    garbage_collected_in_gui_thread.stop()           # start from Python's own policy
    assert gc.isenabled()
    collector = collect_in_gui_thread(0.05)
    try:
        assert not gc.isenabled()
        _Cycle.freed_in.clear()
        for _ in range(2000):
            _Cycle()

        def churn() -> None:                          # would trigger automatic collection many times over
            junk = []
            for i in range(200_000):
                junk.append([i])
                if len(junk) > 1000:
                    junk.clear()

        worker = threading.Thread(target=churn, name="worker")
        worker.start()
        worker.join(60)
        assert not worker.is_alive()
        assert "worker" not in _Cycle.freed_in
        qtbot.waitUntil(lambda: len(_Cycle.freed_in) == 2000, timeout=10000)
        assert set(_Cycle.freed_in) == {threading.main_thread().name}
    finally:
        collector.stop()
    assert gc.isenabled()
