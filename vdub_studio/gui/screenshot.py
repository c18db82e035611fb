"""Open a project in a real window and save screenshots (for the docs and the Xvfb test).

Usage::

    python -m vdub_studio.gui.screenshot PROJECT.vdub OUT.png [--root ROOT.png] [--frame N]
        [--size 1280x720] [--saved-layout 1600x1000]
    python -m vdub_studio.gui.screenshot REEL.vdubreel OUT.png [--size 1280x720]   # the Shots dock

``cv2`` is imported first on purpose: it is what sets the Qt 5 plugin path
that broke real windows (docs/method.md section 8). With ``--analyse`` the
analysis (from the stage cache when it ran before) places the tiers and the
events; without it, a project with a script but no events has its script
aligned by the speech layer so that the tiers show something worth looking at.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path


def _wait(app, cond, timeout: float) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        app.processEvents()
        if cond():
            return True
        time.sleep(0.01)
    return False


def _alignment(project):
    from vdub_studio.media import read_audio
    from vdub_studio.speech import align_speech, lip_events

    samples, rate = read_audio(project.dub_audio_path(), rate=16000, mono=True)
    al = align_speech(samples, rate, script=project.script)
    made = not project.events
    if made:
        project.events = lip_events(al, samples=samples, rate=rate)
    return al, made


def _saved_layout(project: Path, size: tuple[int, int]) -> tuple[bytes, bytes]:
    """The window geometry and dock state a window of ``size`` saves after opening ``project``."""
    from vdub_studio.gui.main_window import MainWindow
    from vdub_studio.gui.settings import AppSettings

    win = MainWindow(AppSettings(organisation="VDub Studio", application="screenshot", audio_enabled=False,
                                 analyse_on_create=False))
    win.resize(*size)
    win.show()
    win.open_project(project, recover=False)
    geometry, state = bytes(win.saveGeometry().data()), bytes(win.saveState().data())
    win.confirm_discard = lambda: True
    win.close()
    return geometry, state


def run(project: Path, out: Path, *, root: Path | None = None, frame: int | None = None,
        mode: str = "side_by_side", dock: str | None = None, overlays: tuple[str, ...] = (),
        size: tuple[int, int] = (1500, 950), analyse: bool = False,
        saved_layout: tuple[int, int] | None = None, mouth: bool = False) -> dict:
    """Save ``out`` (the window) and optionally ``root`` (the X screen); returns facts for the caller.

    With ``saved_layout`` the window starts from the layout a window of that
    size saved (a monitor change), which must not squeeze the viewers.
    """
    try:
        import cv2  # noqa: F401  (see the module docstring)
    except ImportError:
        pass
    from vdub_studio.gui.app import ensure_app

    app = ensure_app(["vdub-studio"])
    from PySide6.QtGui import QGuiApplication

    from vdub_studio.core.project import Project
    from vdub_studio.gui.main_window import MainWindow, default_session_factory
    from vdub_studio.gui.settings import AppSettings

    proj = Project.load(project)
    al, made_events = _alignment(proj) if proj.script and not analyse else (None, False)
    geometry, state = _saved_layout(project, saved_layout) if saved_layout else (b"", b"")
    win = MainWindow(AppSettings(organisation="VDub Studio", application="screenshot", audio_enabled=False,
                                 window_geometry=geometry, window_state=state),
                     session_factory=lambda _p: default_session_factory(proj))
    win.resize(*size)
    win.move(0, 0)
    win.show()
    if not win.open_project(project, recover=False):
        raise SystemExit(f"could not open {project}: {win.errors}")
    if analyse:   # from the stage cache when it was analysed before: quick, and it places the events
        job = win.analyse()
        _wait(app, lambda: job.state != "running", 1800)
        if job.state != "done":
            raise SystemExit(f"analysis {job.state}: {job.error}")
    if al is not None:
        from vdub_studio.pipeline.editing import shift_segments

        off = win.session.dub_start()
        win.timeline.set_alignment(shift_segments(al.words, off), shift_segments(al.phones, off))
        if made_events:   # the events _alignment made sit on the dub's clock too
            win.session.project.events = [e.with_(start=e.start + off, end=e.end + off)
                                          for e in win.session.project.events]
        win.timeline.refresh_events()
    win.review.set_mode(mode)
    events = sorted(win.session.project.events, key=lambda e: e.start)
    if frame is None:
        frame = win.session.timebase.frame_at((events[0].start + events[0].end) / 2) if events else 0
    if events:
        win.model.select_event(events[0].id, events[0].start, events[0].end)
    win.model.set_frame(frame)
    ok_frame = _wait(app, lambda: win.review.last is not None and win.review.last.frame == frame, 20)
    if win.session.analysed:
        _wait(app, lambda: win.curves.tables is not None, 60)   # the motion worker delivered
    _wait(app, lambda: win._face_worker is None, 60)            # the face search of the first frames
    for name in overlays:
        win.overlay_actions[name].setChecked(True)
        win.review.set_overlay(name, True)
    if dock:
        _wait(app, lambda: False, 0.3)
        win.docks[dock].raise_()
    mouth_framed = None
    if mouth:
        _wait(app, lambda: False, 0.3)
        mouth_framed = win.review.frame_mouth()
    _wait(app, lambda: win.timeline.spec_item.image is not None, 10)
    _wait(app, lambda: False, 0.5)
    mesh = win.mesh_view
    mesh_shown = None
    if mesh.backend == "vtk" and mesh.isVisible() and mesh.plotter.interactor.width() > 0:
        import numpy as np

        try:
            mesh_shown = float(np.std(mesh.plotter.screenshot(return_img=True))) > 5.0   # VTK drew something
        except ValueError:   # the render window has no pixels yet (a hidden tab)
            mesh_shown = False
    from vdub_studio.gui.window_layout import viewer_fraction

    win.layout().activate()
    fraction = viewer_fraction(win)
    bar = win.statusBar()
    win.grab().save(str(out))
    if root is not None:
        subprocess.run(["import", "-window", "root", str(root)], check=True, timeout=60)
    facts = {"platform": QGuiApplication.platformName(), "frame_shown": ok_frame, "events": len(events),
             "mesh_backend": mesh.backend, "mesh_shown": mesh_shown, "window": f"{win.width()}x{win.height()}",
             "viewer_fraction": round(fraction, 3), "mouth_framed": mouth_framed, "status_bar_inside": bar.isVisible()
             and bar.geometry().bottom() < win.height(), "title": win.windowTitle().replace(" ", "_")}
    win.confirm_discard = lambda: True
    win.close()
    return facts


def run_reel(reel: Path, out: Path, *, size: tuple[int, int] = (1280, 720), settle_s: float = 1.0) -> dict:
    """Open a reel (its Shots dock and its first shot to review) and save ``out``; returns facts for the caller."""
    try:
        import cv2  # noqa: F401  (see the module docstring)
    except ImportError:
        pass
    from vdub_studio.gui.app import ensure_app

    app = ensure_app(["vdub-studio"])
    from PySide6.QtGui import QGuiApplication

    from vdub_studio.gui.main_window import MainWindow
    from vdub_studio.gui.settings import AppSettings
    from vdub_studio.gui.window_layout import viewer_fraction

    win = MainWindow(AppSettings(organisation="VDub Studio", application="screenshot", audio_enabled=False,
                                 analyse_on_create=False))
    win.resize(*size)
    win.move(0, 0)
    win.show()
    if not win.open_project(reel):
        raise SystemExit(f"could not open {reel}: {win.errors}")
    shots = win.reel.reel.shots
    _wait(app, lambda: len(win.reel.panel.model.thumbnails) == len(shots), 60)
    _wait(app, lambda: win.review is not None and win.review.last is not None, 30)
    _wait(app, lambda: win._face_worker is None, 60)
    _wait(app, lambda: False, settle_s)
    win.layout().activate()
    dock = win.docks["Shots"]
    facts = {"platform": QGuiApplication.platformName(), "window": f"{win.width()}x{win.height()}",
             "viewer_fraction": round(viewer_fraction(win), 3), "shots_dock": f"{dock.width()}x{dock.height()}",
             "shots_visible": dock.isVisible() and not dock.visibleRegion().isEmpty(),
             "open_shot": win.reel.current, "thumbnails": len(win.reel.panel.model.thumbnails)}
    win.grab().save(str(out))
    win.confirm_discard = lambda: True
    win.close()
    return facts


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("project", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("--root", type=Path)
    ap.add_argument("--frame", type=int)
    ap.add_argument("--mode", default="side_by_side")
    ap.add_argument("--dock", help="raise this panel (for example Curves or Pre-flight)")
    ap.add_argument("--overlay", action="append", default=[], choices=["landmarks", "mesh", "mask"])
    ap.add_argument("--analyse", action="store_true", help="run the analysis first (curves, meshes, metrics)")
    ap.add_argument("--size", default="1500x950", help="window size WxH")
    ap.add_argument("--saved-layout", help="start from the layout a window of this size (WxH) saved")
    ap.add_argument("--mouth", action="store_true", help="frame the tracked mouth in the viewers (Z)")
    a = ap.parse_args(argv)

    def wh(text):
        w, h = text.lower().split("x")
        return int(w), int(h)

    from vdub_studio.gui.reel_controller import is_reel

    if is_reel(a.project):
        facts = run_reel(a.project, a.out, size=wh(a.size))
        print(" ".join(f"{k}={v}" for k, v in facts.items()))
        return 0
    facts = run(a.project, a.out, root=a.root, frame=a.frame, mode=a.mode, dock=a.dock, overlays=tuple(a.overlay),
                analyse=a.analyse, size=wh(a.size), saved_layout=wh(a.saved_layout) if a.saved_layout else None, mouth=a.mouth)
    print(" ".join(f"{k}={v}" for k, v in facts.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
