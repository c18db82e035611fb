"""Start the editing application.

``cv2`` from opencv-contrib-python (pulled in by mediapipe) points
``QT_QPA_PLATFORM_PLUGIN_PATH`` at its own Qt 5 plugins when imported; Qt 6
then fails to load ``xcb`` in a real window. :func:`qt_plugin_hygiene` removes
that value before the QApplication exists (docs/method.md section 8).
"""

from __future__ import annotations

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
    return app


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
