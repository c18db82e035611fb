"""Start the editing application.

``cv2`` from opencv-contrib-python (pulled in by mediapipe) points
``QT_QPA_PLATFORM_PLUGIN_PATH`` at its own Qt 5 plugins when imported; Qt 6
then fails to load ``xcb`` in a real window. :func:`qt_plugin_hygiene` removes
that value before the QApplication exists (docs/method.md section 8).

Python's cyclic garbage collector runs in whichever thread happens to allocate.
When it frees a Qt widget from a render or analysis worker, the worker holds a
Qt lock and waits for the GIL while the GUI thread holds the GIL and waits for
that lock: the editor freezes for good (seen in CI: a worker collecting the
widgets of a closed window). :func:`collect_in_gui_thread` turns automatic
collection off and collects from a timer in the GUI thread instead
(pyqtgraph's ``GarbageCollector``).
"""

from __future__ import annotations

import gc
import os
import sys
from pathlib import Path

_CV2_MARKERS = ("cv2", "opencv")


def qt_plugin_hygiene(environ: dict[str, str] | None = None) -> str | None:
    """Drop a plugin path that belongs to OpenCV's Qt 5; return what was removed."""
    env = os.environ if environ is None else environ
    value = env.get("QT_QPA_PLATFORM_PLUGIN_PATH")
    if value and any(m in value.lower() for m in _CV2_MARKERS):
        del env["QT_QPA_PLATFORM_PLUGIN_PATH"]
        return value
    return None


def ensure_app(argv: list[str] | None = None):
    """The QApplication, created once with clean plugin paths."""
    qt_plugin_hygiene()
    from PySide6.QtWidgets import QApplication

    app = QApplication.instance()
    if app is None:
        app = QApplication(list(argv if argv is not None else sys.argv[:1]))
        app.setOrganizationName("VDub Studio")
        app.setApplicationName("VDub Studio")
        app.setWindowIcon(app_icon())
        app._vdub_gc = collect_in_gui_thread()
    return app


class GuiThreadCollector:
    """Cyclic garbage collection only in the GUI thread, while this object is started.

    A thin owner of pyqtgraph's ``GarbageCollector`` (which disables automatic
    collection and collects on a timer) that can also be stopped: ``stop``
    collects once more and gives automatic collection back.
    """

    def __init__(self, interval_s: float = 1.0) -> None:
        from pyqtgraph.util.garbage_collector import GarbageCollector

        self._was_enabled = gc.isenabled()
        self._collector = GarbageCollector(interval=interval_s)

    def stop(self) -> None:
        """Collect now (in the calling thread: the GUI thread) and restore automatic collection."""
        if not self._collector.timer.isActive():
            return
        self._collector.timer.stop()
        gc.collect()
        if self._was_enabled:
            gc.enable()


def collect_in_gui_thread(interval_s: float = 1.0) -> GuiThreadCollector:
    """Start collecting garbage from the GUI thread only; call from the GUI thread."""
    return GuiThreadCollector(interval_s)


def app_icon():
    """The application icon from the shipped resources (the desktop entry names the same file)."""
    from PySide6.QtGui import QIcon, QPixmap

    from vdub_studio.core.resources import APP_ICON, read_resource

    pixmap = QPixmap()
    pixmap.loadFromData(read_resource(APP_ICON), "SVG")
    return QIcon(pixmap)


def main(project: str | Path | None = None, *, argv: list[str] | None = None) -> int:
    """Run the editor, optionally opening ``project``; return the exit code."""
    app = ensure_app(argv)
    # cv2 may be imported by the pipeline after start-up; keep the path clean for child processes too.
    from vdub_studio.gui.main_window import MainWindow
    from vdub_studio.gui.settings import AppSettings

    settings = AppSettings.load()
    win = MainWindow(settings)
    win.show_restored()
    if project is not None:
        win.open_project(Path(project))
    code = app.exec()
    settings.save()
    from PySide6.QtCore import QThreadPool

    QThreadPool.globalInstance().waitForDone(10000)  # no worker may outlive the interpreter
    return int(code)
