"""GUI test set-up: offscreen Qt, no leaked threads, and a session built on in-memory media."""

from __future__ import annotations

import os
import threading
from fractions import Fraction
from pathlib import Path

ROOT_DIR = Path(__file__).resolve().parents[2]

# Only the real-window test (run in its own process) uses xcb.
os.environ["QT_QPA_PLATFORM"] = "offscreen"
os.environ.pop("QT_QPA_PLATFORM_PLUGIN_PATH", None)

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from vdub_studio.core.commands import Aspect, Change, Command, FrameRange  # noqa: E402
from vdub_studio.core.errors import VdubError  # noqa: E402
from vdub_studio.core.events import EventKind, EventStatus, LipEvent  # noqa: E402
from vdub_studio.core.performance import ARKIT_NAMES  # noqa: E402
from vdub_studio.core.progress import Progress  # noqa: E402
from vdub_studio.core.project import MediaRef, MethodParams, Project, ProjectSnapshot  # noqa: E402
from vdub_studio.core.timebase import Timebase  # noqa: E402
from vdub_studio.media import MediaInfo  # noqa: E402
from vdub_studio.pipeline.editing import AnalysisHandoff, CurveTables, MotionView, shift_segments  # noqa: E402
from vdub_studio.speech.align import Segment, SpeechAlignment  # noqa: E402


@pytest.fixture(autouse=True)
def no_dangling_threads(request):
    """Fail a test that leaves a worker or Python thread running (napari pattern)."""
    before = set(threading.enumerate())
    yield
    from PySide6.QtCore import QThreadPool
    from PySide6.QtWidgets import QApplication

    pool = QThreadPool.globalInstance()
    pool.waitForDone(5000)
    app = QApplication.instance()
    if app is not None:
        app.processEvents()
    leaked = [t for t in threading.enumerate() if t not in before and t.is_alive() and not t.daemon]
    for t in leaked:
        t.join(2.0)
    leaked = [t for t in leaked if t.is_alive()]
    if pool.activeThreadCount() or leaked:
        pytest.fail(f"test left threads running: pool={pool.activeThreadCount()} python={leaked}")


@pytest.fixture(autouse=True)
def garbage_collected_in_gui_thread(qapp):
    """Collect cycles only in the GUI thread during a GUI test, as the application does.

    Without this, a worker thread of a later test may run the collector on the
    widgets of an earlier test's window and deadlock with the GUI thread
    (``vdub_studio/gui/app.py``).
    """
    from vdub_studio.gui.app import collect_in_gui_thread

    collector = collect_in_gui_thread(0.5)
    yield collector
    collector.stop()


@pytest.fixture(autouse=True)
def drag_rate_limit_off():
    """Scene drags arrive at once (pyqtgraph's own tests do the same)."""
    import pyqtgraph as pg

    old = pg.getConfigOption("mouseRateLimit")
    pg.setConfigOption("mouseRateLimit", -1)
    yield
    pg.setConfigOption("mouseRateLimit", old)


class ArrayReader:
    """Random access to frames synthesised on demand (like media.VideoReader.frame)."""

    def __init__(self, n: int, h: int = 48, w: int = 64, seed: int = 0) -> None:
        self.n, self.h, self.w, self.seed = n, h, w, seed
        self.calls: list[int] = []

    def frame(self, t: int) -> np.ndarray:
        self.calls.append(int(t))
        img = np.zeros((self.h, self.w, 3), np.uint8)
        img[..., 0] = (t * 3 + self.seed * 40) % 256
        img[..., 1] = np.linspace(0, 255, self.w, dtype=np.uint8)[None, :]
        img[..., 2] = 90
        return img


def fake_info(path: str, n_frames: int, fps: int, *, extra_s: float = 0.0) -> MediaInfo:
    """A probe of an in-memory clip of ``n_frames`` at ``fps`` (64x48)."""
    return MediaInfo(path=Path(path), container="memory", codec="raw", pix_fmt="rgb24", width=64, height=48,
                     rotation=0, fps=Fraction(fps), average_rate=Fraction(fps), is_vfr=False, n_frames=n_frames,
                     duration=n_frames / fps + extra_s, start_time=0.0)


class FakeSession:
    """An :class:`~vdub_studio.pipeline.editing.EditingSession` on in-memory arrays.

    The composite darkens a mouth box inside closures; an analysis re-detects
    the automatic events the project holds (nothing new); the curves are ramps.
    ``tests/gui/test_session_protocol.py`` checks that it agrees with the protocol.
    """

    def __init__(self, project: Project, n_frames: int = 75, fps: int = 25) -> None:
        from vdub_studio.core.commands import Document

        self.project = project
        self.timebase = Timebase(Fraction(fps), n_frames)
        self.document = Document(project, self.timebase)
        self.readers = {"target": ArrayReader(n_frames, seed=0), "dubber": ArrayReader(n_frames, seed=1)}
        self.target_info = fake_info("target.mp4", n_frames, fps)
        self.dubber_info = fake_info("dubber.mp4", n_frames, fps, extra_s=0.3)
        rate = 16000
        rng = np.random.default_rng(0)
        t = np.arange(int(rate * n_frames / fps)) / rate
        env = (np.sin(2 * np.pi * 1.5 * t) > 0).astype(np.float32)
        self._audio = ((rng.standard_normal(t.size) * 0.2 + np.sin(2 * np.pi * 220 * t)) * env * 0.3).astype(np.float32)
        self.dub_rate = rate
        self.words = [(0.2, 0.8, "bin"), (0.9, 1.6, "blue")]
        self.phones = [(0.2, 0.35, "B"), (0.35, 0.6, "IH"), (0.6, 0.8, "N")]
        self._alignment = SpeechAlignment(words=tuple(Segment(*w) for w in self.words),
                                          phones=tuple(Segment(*p) for p in self.phones),
                                          source="alignment", reliable=True)
        f = np.linspace(0, 1, n_frames, dtype=np.float32)
        self.tables = CurveTables(names=tuple(ARKIT_NAMES), raw=np.tile(f[:, None], (1, 52)) * 0.5,
                                  corrected=np.tile(f[:, None], (1, 52)) * 0.6,
                                  final=np.tile(f[:, None], (1, 52)) * 0.7, index=np.arange(n_frames),
                                  energy={"d_b": f, "d_m": f * 0.5, "d_f": f * 0.1})
        self.target_track = None
        self.dubber_track = None
        self._analysed = False
        self.summary: dict = {}
        self.rendered: list[int] = []
        self.invalidated: list = []
        self.exported: list[tuple[Path, str]] = []
        self.provenance: list[bool] = []
        self.analyse_calls = 0
        self.interior_dropped = 0
        self.figures: dict | None = None     #: what :meth:`metrics` returns (None: not computable)
        self.closed = False

    @property
    def analysed(self) -> bool:
        return self._analysed or self.target_track is not None

    @analysed.setter
    def analysed(self, value: bool) -> None:   # a test declares the shot analysed without tracks
        self._analysed = bool(value)

    @property
    def alignment(self) -> SpeechAlignment | None:
        return self._alignment

    @property
    def dub_audio_samples(self) -> np.ndarray:
        return self._audio

    def clip_frame(self, role: str, k: int) -> np.ndarray:
        return self.readers[role].frame(k)

    def source_frame(self, role: str, t: int, *, doc: ProjectSnapshot | None = None) -> np.ndarray:
        return self.readers[role].frame(t)

    def dubber_index(self, t: int, *, doc: ProjectSnapshot | None = None) -> int:
        return int(t)

    def dub_start(self) -> float:
        return float(self.project.params.dubber_offset_s or 0.0)

    def dub_audio(self, rate: int | None = None) -> tuple[np.ndarray, int]:
        return self._audio, self.dub_rate

    def apply(self, command: Command) -> FrameRange:
        return self.refresh(*self.edit(command))

    def revert(self, command: Command) -> FrameRange:
        return self.refresh(*self.edit(command, undo=True))

    def edit(self, command: Command, *, undo: bool = False) -> tuple[MethodParams, Change]:
        before = self.project.params
        return before, (command.undo(self.document) if undo else command.do(self.document))

    def refresh(self, params_before: MethodParams, change: Change) -> FrameRange:
        if Aspect.TEETH in change.aspects:
            self.invalidate_interior()
        self.invalidated.append(change.frames)
        return change.frames

    def invalidate(self, frames: FrameRange | None = None) -> None:
        self.invalidated.append(frames)

    def invalidate_interior(self) -> None:
        self.interior_dropped += 1

    def composite_frame(self, t: int, *, cancel: threading.Event | None = None,
                        doc: ProjectSnapshot | None = None) -> np.ndarray:
        self.rendered.append(int(t))
        img = self.readers["target"].frame(t).copy()
        s = self.timebase.time_of(t)
        events = (self.project.snapshot() if doc is None else doc).events
        if any(e.start <= s < e.end and e.kind is EventKind.BILABIAL for e in events):
            img[20:30, 20:44] = 0
        return img

    def motion_view(self) -> MotionView | None:
        off = self.dub_start()
        return MotionView(self.tables, shift_segments(self._alignment.words, off),
                          shift_segments(self._alignment.phones, off))

    def analyse(self, progress: Progress | None = None, *, apply_events: bool = True,
                until: str = "retrieval", doc: ProjectSnapshot | None = None) -> tuple[LipEvent, ...]:
        """Pretends to analyse: detects the automatic events the project holds (so nothing changes)."""
        import time

        for i in range(200):
            progress.update(i, 200, "analysing")
            time.sleep(0.01)
        self.analyse_calls += 1
        events = (self.project.snapshot() if doc is None else doc).events
        return tuple(e for e in events if e.status is EventStatus.AUTOMATIC)

    def motion_key(self) -> str:
        return repr(self.project.params)

    def adopt_analysis(self, handoff: AnalysisHandoff, key_before: str,
                       progress: Progress | None = None) -> tuple[LipEvent, ...]:
        self.target_track, self.dubber_track = handoff.state.target_track, handoff.state.dubber_track
        self.summary = dict(handoff.summary)
        return handoff.state.detected

    def export_formats(self) -> tuple[str, ...]:
        return ("mp4", "prores", "png")

    def export(self, output: str | Path, fmt: str = "mp4", progress: Progress | None = None,
               frame_range: tuple[int, int | None] | None = None, overwrite: bool = True,
               crf: int | None = None, burn_in: bool = False, provenance: bool = True,
               doc: ProjectSnapshot | None = None) -> int:
        for i in range(5):
            progress.update(i, 5, "exporting")
        Path(output).write_bytes(b"ok")
        self.exported.append((Path(output), fmt))
        self.export_options = {"frame_range": frame_range, "crf": crf, "burn_in": burn_in}
        self.provenance.append(provenance)
        return 5

    def metrics(self, progress: Progress | None = None, *, doc: ProjectSnapshot | None = None) -> dict:
        if self.figures is None:
            raise VdubError("the metrics need the analysed shot: run the analysis first")
        return dict(self.figures)

    def save(self) -> None:
        self.project.save()

    def close(self) -> None:
        self.closed = True


def make_project(folder: Path) -> Project:
    ref = MediaRef("clip.mp4", 1, "0" * 64)
    proj = Project(folder, ref, ref)
    proj.events = [LipEvent(0.6, 0.8, id="a"), LipEvent(1.6, 1.8, id="b", kind=EventKind.LABIODENTAL)]
    return proj


@pytest.fixture
def session(tmp_path) -> FakeSession:
    return FakeSession(make_project(tmp_path / "t.vdub"))


@pytest.fixture
def null_sink(tmp_path_factory, monkeypatch):
    """A real PulseAudio server with a null sink, private to the test (scripts/dev.sh installs pulseaudio).

    PortAudio (under sounddevice) reaches it through ALSA's pulse plugin; the
    sink consumes the samples at the real rate, so the sound card's clock is
    real. The server is stopped by its process id when the test ends.
    """
    import shutil
    import subprocess
    import time

    exe = shutil.which("pulseaudio")
    if exe is None:
        if os.environ.get("CI", "").lower() in ("1", "true", "yes"):
            pytest.fail("pulseaudio is not installed (scripts/dev.sh installs it)")
        pytest.skip("pulseaudio is not installed")
    run = tmp_path_factory.mktemp("pulse")
    socket = run / "native"
    env = dict(os.environ, XDG_RUNTIME_DIR=str(run), HOME=str(run))
    proc = subprocess.Popen([exe, "-n", "--daemonize=no", "--exit-idle-time=-1", "--use-pid-file=no",
                             "--system=false", "--disable-shm=yes",
                             "-L", "module-null-sink sink_name=vdub_null rate=48000",
                             "-L", f"module-native-protocol-unix socket={socket} auth-anonymous=1"],
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 10
        while not socket.exists():
            if proc.poll() is not None or time.monotonic() > deadline:
                pytest.fail("the PulseAudio test server did not start")
            time.sleep(0.05)
        monkeypatch.setenv("PULSE_SERVER", f"unix:{socket}")
        # ALSA's pulse plugin (PortAudio's way to PulseAudio) stalls after its first blocks with the
        # server's default 2 ms-scale buffer on a loaded machine; 200 ms of buffer keeps it streaming
        # (the latency is reported to PortAudio, and the position the picture follows accounts for it)
        monkeypatch.setenv("PULSE_LATENCY_MSEC", "200")
        import sounddevice as sd

        sd._terminate()      # PortAudio lists devices when it starts: start it again with the server up
        sd._initialize()
        yield f"unix:{socket}"
        sd._terminate()
        sd._initialize()
    finally:
        proc.terminate()
        try:
            proc.wait(5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)
