"""``vdub-studio bench ui``: responsiveness of the editor on a real project.

Figures:

- ``preview_latency_ms``: from pushing an edit that touches the current frame
  to the re-rendered frame arriving in the review view (median of repeats), at
  512x512 when the HDTF-style clips exist; ``direct_render_ms`` is the same
  frame rendered by a plain ``Session.composite_frame`` call, side by side, and
  ``preview_overhead_ratio`` their ratio; ``edit_apply_ms`` is the time
  the GUI thread spends pushing the edit (the motion update itself runs on the
  edit worker); ``max_stall_ms_edit`` the longest stall meanwhile;
- ``max_stall_ms_analysis`` / ``max_stall_ms_export``: the longest gap of a
  5 ms heartbeat timer on the GUI thread beyond its interval while the job runs;
- ``cancel_ms``: from pressing cancel on an export to the job reporting its end;
- ``playback_frames_shown``: the fraction of the frames passed during 4 s of 1x
  playback from frame 0, with no preview cached, that the composite view showed
  (1.0: the preview kept up with every frame); ``max_stall_ms_playback`` the
  longest stall meanwhile;
- ``viewer_width_fraction_1600`` / ``viewer_width_fraction_1280``: the review
  area's share of the window width after opening the project at 1600x1000, and
  after reopening it at 1280x720 (aim at least 0.6), from the widgets' geometry;
  ``status_bar_visible_1280``: the window really is 720 px tall and its status
  bar lies inside it;
- ``av_offset_ms``: with an output device, during 3 s of 1x playback with
  sound, the median of (the dub's time being heard when a frame is shown)
  minus (that frame's centre), from PortAudio's output times (aim within one
  frame); None without a device (run it against a PulseAudio null sink:
  ``docs/benchmarks.md``);
- ``zoom_latency_ms``: from a zoom step (``ReviewView.zoom_by``) to all three
  viewers repainted (median of repeats, after the analysis, framing the
  tracked mouth first; aim at most 50).

It lives under ``gui`` (not ``bench``) because it drives Qt; the registry in
``vdub_studio.bench`` names it by module path only.
"""

from __future__ import annotations

import os
import statistics
import tempfile
import time
from pathlib import Path

from vdub_studio.core.progress import Progress, null_progress

HEARTBEAT_MS = 5
#: Seconds of 1x playback (from frame 0, nothing cached) in which the shown frames are counted.
PLAYBACK_S = 4.0


class _Heartbeat:
    """Measures the longest event-loop stall while it runs."""

    def __init__(self) -> None:
        from PySide6.QtCore import QTimer

        self.timer = QTimer()
        self.timer.setInterval(HEARTBEAT_MS)
        self.timer.timeout.connect(self._tick)
        self.last = 0.0
        self.worst = 0.0

    def _tick(self) -> None:
        now = time.perf_counter()
        if self.last:
            self.worst = max(self.worst, (now - self.last) * 1000 - HEARTBEAT_MS)
        self.last = now

    def __enter__(self) -> "_Heartbeat":
        self.last, self.worst = 0.0, 0.0
        self.timer.start()
        return self

    def __exit__(self, *exc) -> None:
        self.timer.stop()


def _spin(app, cond, timeout: float) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        app.processEvents()
        if cond():
            return True
        time.sleep(0.001)
    return False


def _clips(testdata: Path) -> tuple[Path, Path, str | None]:
    v = testdata / "video"
    hi = (v / "sadtalker_WDA_KatieHill_000.mp4", v / "sadtalker_WDA_AlexandriaOcasioCortez_000.mp4", None)
    if hi[0].is_file() and hi[1].is_file():
        return hi
    return v / "grid_bbaf2n.mpg", v / "grid_pwij3p.mpg", "place white in j three please"


def layout_figures(app, win, folder: Path) -> dict:
    """The viewers' share of the width at 1600x1000 (as opened) and after reopening at 1280x720."""
    from vdub_studio.gui.window_layout import viewer_fraction

    win.layout().activate()
    at_1600 = viewer_fraction(win)
    win.resize(1280, 720)
    _spin(app, lambda: False, 0.3)
    if not win.open_project(folder, recover=False):
        raise RuntimeError(f"could not reopen the bench project: {win.errors}")
    _spin(app, lambda: False, 1.0)
    win.layout().activate()
    bar = win.statusBar()
    visible = bool(win.height() <= 720 and bar.isVisible() and bar.geometry().bottom() < win.height())
    out = {"viewer_width_fraction_1600": round(at_1600, 3), "viewer_width_fraction_1280": round(viewer_fraction(win), 3),
           "status_bar_visible_1280": visible, "window_1280": [win.width(), win.height()]}
    win.resize(1600, 1000)
    _spin(app, lambda: False, 0.3)
    return out


def zoom_latency(app, win, repeats: int = 11) -> float | None:
    """Median ms from a zoom step to the three viewers repainted (mouth framed first when tracked)."""
    review = win.review
    if review is None or review.last is None:
        return None
    review.frame_mouth()
    app.processEvents()
    times = []
    for i in range(repeats):
        start = time.perf_counter()
        review.zoom_by(1.5 if i % 2 == 0 else 1 / 1.5)
        for panel in review.panels.values():
            if panel.isVisible():
                panel.view.viewport().repaint()
        times.append((time.perf_counter() - start) * 1000)
        app.processEvents()
    review.fit()
    return round(statistics.median(times), 2)


def av_offset(app, win, seconds: float = 3.0) -> float | None:
    """Median ms between the sound heard and the centre of the frame shown, over 1x playback with sound."""
    from vdub_studio.gui.review.transport import AudioOut

    tr = win.transport
    old = tr.audio
    tr.audio = AudioOut(old.samples, old.rate, enabled=True)
    if not tr.audio.available:
        tr.audio = old
        return None
    tb = win.session.timebase
    fps = float(tb.fps)
    offsets: list[float] = []

    def shown(r) -> None:
        heard = tr.audio.position()
        if heard is not None and tr.playing:
            offsets.append((heard - (tb.time_of(r.frame) + 0.5 / fps)) * 1000)

    win.preview.frame_ready.connect(shown)
    try:
        win.model.set_frame(0)
        tr.play()
        _spin(app, lambda: False, min(seconds, tb.duration - 0.2))
        tr.pause()
    finally:
        win.preview.frame_ready.disconnect(shown)
        tr.audio.stop()
        tr.audio = old
    return round(statistics.median(offsets), 1) if offsets else None


def run(*, testdata: Path, progress: Progress | None = None, repeats: int = 7) -> dict:
    """Measure the editor's responsiveness; returns JSON-ready figures."""
    progress = progress or null_progress()
    if not os.environ.get("DISPLAY"):
        os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
    from vdub_studio.gui.app import ensure_app

    app = ensure_app(["vdub-studio-bench"])
    from vdub_studio.core.commands import AddEventCommand, DeleteEventCommand
    from vdub_studio.core.events import LipEvent
    from vdub_studio.core.project import Project
    from vdub_studio.gui.main_window import MainWindow
    from vdub_studio.gui.settings import AppSettings

    target, dubber, script = _clips(Path(testdata))
    with tempfile.TemporaryDirectory(prefix="vdub-bench-ui-") as tmp:
        folder = Path(tmp) / "bench.vdub"
        Project.create(folder, target, dubber, script=script)
        win = MainWindow(AppSettings(organisation="VDub Studio", application="bench-ui", audio_enabled=False))
        win.confirm_discard = lambda: True
        win.resize(1600, 1000)
        win.show()
        if not win.open_project(folder, recover=False):
            raise RuntimeError(f"could not open the bench project: {win.errors}")
        _spin(app, lambda: False, 1.5)  # let the first layout and paints happen before measuring
        layout = layout_figures(app, win, folder)
        session = win.session
        heart = _Heartbeat()

        progress.update(0.05, message="analysis")
        with heart:
            job = win.analyse()
            _spin(app, lambda: job.state != "running", 900)
        stall_analysis = heart.worst
        analysis_state = job.state

        # edit-to-preview latency, against a plain render of the same frame
        tb = session.timebase
        frame = tb.n_frames // 2
        win.model.set_frame(frame)
        _spin(app, lambda: win.review.last is not None and win.review.last.frame == frame, 60)
        latencies, direct, push_ms = [], [], []
        t0 = tb.time_of(frame)
        edit_stall = 0.0
        for i in range(repeats):
            progress.update(0.4 + 0.3 * i / repeats, message="edit-to-preview latency")
            ev = LipEvent(t0, t0 + 2.0 / float(tb.fps))
            last_id = win.preview.latest.request_id if win.preview.latest else 0
            _spin(app, lambda: False, 0.6)  # edits come seconds apart: let the last one's follow-ups finish
            with heart:
                start = time.perf_counter()
                win.controller.push(AddEventCommand(ev))
                push_ms.append((time.perf_counter() - start) * 1000)
                ok = _spin(app, lambda: win.review.last is not None and win.review.last.request_id > last_id
                           and win.review.last.frame == frame and not win.controller.busy, 60)
            edit_stall = max(edit_stall, heart.worst)
            if ok:
                latencies.append((time.perf_counter() - start) * 1000)
            win.controller.push(DeleteEventCommand(ev.id))
            _spin(app, lambda: win.preview._worker is None and not win.controller.busy, 60)
            session.invalidate(None)
            s = time.perf_counter()
            session.composite_frame(frame)
            direct.append((time.perf_counter() - s) * 1000)
            session.invalidate(None)

        zoom_ms = zoom_latency(app, win)
        av_ms = av_offset(app, win)

        progress.update(0.65, message="playback")
        session.invalidate(None)
        win.preview.invalidate(0, tb.n_frames)
        win.model.set_frame(0)
        _spin(app, lambda: win.preview._worker is None, 30)
        shown: set[int] = set()
        win.preview.frame_ready.connect(lambda r: shown.add(r.frame))
        play_s = min(PLAYBACK_S, (tb.n_frames - 1) / float(tb.fps))
        with heart:
            win.transport.play()
            _spin(app, lambda: False, play_s)
            win.transport.pause()
        stall_playback = heart.worst
        passed = min(int(play_s * float(tb.fps)), tb.n_frames - 1)
        playback_fraction = len([f for f in shown if f <= passed]) / max(passed, 1)
        _spin(app, lambda: win.preview._worker is None, 30)

        progress.update(0.7, message="export")
        out = Path(tmp) / "out.mp4"
        with heart:
            job = win.start_export(out, "mp4")
            _spin(app, lambda: job.state != "running", 900)
        stall_export = heart.worst
        export_state = job.state

        progress.update(0.85, message="cancel")
        job = win.start_export(Path(tmp) / "cancelled.mp4", "mp4")
        _spin(app, lambda: job.fraction > 0.05 or job.state != "running", 120)
        job.cancel()
        _spin(app, lambda: job.state != "running", 60)
        cancel_ms = ((job.ended_at or time.perf_counter()) - job.cancel_requested_at) * 1000 \
            if job.cancel_requested_at else None
        cancel_state = job.state
        win.close()
        app.processEvents()

    lat = statistics.median(latencies) if latencies else None
    d = statistics.median(direct) if direct else None
    progress.update(1.0, message="done")
    return {
        "clip": target.name,
        "frame_size": [int(session.target_info.width), int(session.target_info.height)],
        "preview_latency_ms": round(lat, 1) if lat is not None else None,
        "direct_render_ms": round(d, 1) if d is not None else None,
        "edit_apply_ms": round(statistics.median(push_ms), 1) if push_ms else None,
        "preview_overhead_ratio": round(lat / d, 2) if lat and d else None,
        "max_stall_ms_edit": round(edit_stall, 1),
        "max_stall_ms_analysis": round(stall_analysis, 1),
        "max_stall_ms_export": round(stall_export, 1),
        "playback_frames_shown": round(playback_fraction, 3),
        "max_stall_ms_playback": round(stall_playback, 1),
        "cancel_ms": round(cancel_ms, 1) if cancel_ms is not None else None,
        **layout,
        "zoom_latency_ms": zoom_ms,
        "av_offset_ms": av_ms,
        "states": {"analysis": analysis_state, "export": export_state, "cancel": cancel_state},
        "repeats": len(latencies),
    }
