"""Analysing and rendering a reel's shots in parallel on Ray (docs/reels.md, "Batch").

Each shot is one task: a plain, picklable :class:`ShotJob` (the shot project's
folder and what to do) runs :func:`run_shot` on a worker, which opens the shot
project, runs the existing per-shot entry (:func:`~vdub_studio.pipeline.dub.analyse`,
or :func:`~vdub_studio.pipeline.dub.render_project`) with the project's own stage
cache, and returns a :class:`ShotOutcome`. The driver (:func:`run_reel`), not a
worker, writes ``reel.json``: it records each outcome as it arrives, changing
only that shot in the file (:meth:`~vdub_studio.core.reel.Reel.commit_shot`), so
an approval the editor saves meanwhile stays.

- One shot's failure is recorded on that shot (status "needs review", its
  error sentence) and never stops the others.
- An interrupted run resumes: a shot whose analysis is complete for its
  current inputs (:func:`analysis_done`: the fingerprint of the inputs stored
  in its project when the analysis finished, and its kept face tracks) is not
  sent again; a shot that was half done finds its finished stages in its cache.
- Ctrl-C (or a cancelled :class:`~vdub_studio.core.progress.Progress`) cancels the
  running tasks (their workers are stopped) and shuts down the Ray runtime this
  run started; what finished is saved.
- By default a local Ray runtime is started for the run (``ray.init`` with one
  CPU per worker, no dashboard) and shut down at the end; ``address`` joins an
  existing cluster instead, whose nodes see the reel at the same path.
- ``workers=0`` runs the same jobs in this process, one after another (the
  benchmark's baseline, and a machine without Ray).

Progress reaches the driver as each task yields it (a Ray streaming
generator: the task never waits for the driver): per shot (fraction and the
stage's words) and per reel (shots finished), as :class:`ReelEvent` objects
handed to the caller's ``on_event``; the command line draws them, the editor
can subscribe the same way.

The shots go to the workers with the most work first (:func:`longest_first`),
and each worker keeps its share of the machine's cores
(:func:`thread_budget`: its decoders' and numeric libraries' threads), so
that the workers do not fight over them. In this process (``workers=0``) a
shot keeps every core, as it would outside a batch.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

from vdub_studio.core.atomic import atomic_write_text
from vdub_studio.core.errors import Cancelled, NoFaceError, VdubError
from vdub_studio.core.progress import Progress, null_progress
from vdub_studio.core.reel import Reel, ShotStatus

#: Bump when a complete analysis of the same inputs would differ (then every shot is analysed again).
BATCH_VERSION = 1
#: How often the driver looks at its tasks (seconds).
POLL_S = 0.1
#: Seconds a local runtime's processes get to end after ``ray.shutdown`` before they are stopped.
SHUTDOWN_GRACE_S = 5.0
#: Memory for Ray's object store (results are small: outcomes, never frames).
OBJECT_STORE_BYTES = 128 * 1024 * 1024


@dataclass(frozen=True)
class ShotJob:
    """One shot's work, as sent to a worker (plain data).

    Parameters
    ----------
    shot : str
        The shot's name.
    project : str
        Absolute path of the shot project folder.
    kind : {"analyse", "render"}
    output : str, optional
        For ``render``: the file or folder to write.
    fmt : str
        For ``render``: ``"mp4"``, ``"prores"`` or ``"png"``.
    provenance : bool
        For ``render``: sign the output (``docs/provenance.md``).
    """

    shot: str
    project: str
    kind: str = "analyse"
    output: str | None = None
    fmt: str = "png"
    provenance: bool = True


@dataclass(frozen=True)
class ShotOutcome:
    """What a shot's task did.

    Attributes
    ----------
    shot : str
    ok : bool
    status : ShotStatus
        The shot's status afterwards.
    error : str
        One sentence when it failed ("" otherwise).
    skip_reason : str
        Set when the full analysis found no face to dub.
    seconds : float
        Wall time of the task on its worker.
    pid : int
        The process that ran it.
    frames : int
        Frames rendered (``render``).
    cpu_s : float
        CPU time (all threads) its process spent on it.
    threads : int
        The decoder and numeric-library thread budget it ran with (0: this
        process's own, every core; see :func:`thread_budget`).
    """

    shot: str
    ok: bool
    status: ShotStatus
    error: str = ""
    skip_reason: str = ""
    seconds: float = 0.0
    pid: int = 0
    frames: int = 0
    cpu_s: float = 0.0
    threads: int = 0


@dataclass(frozen=True)
class ReelEvent:
    """A progress report of a reel run.

    Attributes
    ----------
    shot : str or None
        The shot it is about (None: the reel as a whole).
    kind : {"progress", "started", "done", "failed", "kept"}
        ``kept``: the shot's results were valid and it was not run again.
    fraction : float
        The shot's progress (``progress``), or the reel's (shots finished / shots to do).
    message : str
    outcome : ShotOutcome or None
    """

    shot: str | None
    kind: str
    fraction: float = 0.0
    message: str = ""
    outcome: ShotOutcome | None = None


@dataclass
class RunSummary:
    """What :func:`run_reel` did."""

    ran: list[str] = field(default_factory=list)        #: shots sent to a worker
    kept: list[str] = field(default_factory=list)       #: shots whose results were valid (not run again)
    failed: list[str] = field(default_factory=list)
    outcomes: dict[str, ShotOutcome] = field(default_factory=dict)
    seconds: float = 0.0


# ----------------------------------------------------------------- validity


def analysis_fingerprint(project) -> str:
    """Content hash of everything a shot's analysis depends on (media, parameters, script, face, placement)."""
    from dataclasses import asdict

    doc = {
        "version": BATCH_VERSION,
        "target": project.target.sha256,
        "dubber": None if project.dubber is None else project.dubber.sha256,
        "dub_audio": None if project.dub_audio is None else project.dub_audio.sha256,
        "script": project.script, "target_script": project.target_script,
        "params": asdict(project.params),
        "faces": [project.target_face, project.dubber_face],   # a (frame, x, y) pick writes as a list
        "shot": None if project.shot is None else project.shot.to_dict(),
    }
    return hashlib.sha256(json.dumps(doc, sort_keys=True, default=str).encode()).hexdigest()[:32]


#: Where a shot's analysis mark is kept (the project's cache, beside the summary it vouches for).
MARK_FILE = "reel_analysis.json"


def analysis_mark(project) -> dict:
    """The mark stored when the shot's analysis finished (``{}`` without one).

    Computed, so kept in the cache; a project saved before it left the
    document (schema 2) still has it there, read then.
    """
    try:
        return dict(json.loads((project.cache_dir / MARK_FILE).read_text()))
    except (OSError, ValueError, TypeError):
        return dict(project.legacy.get("reel_analysis") or {})


def analysis_done(project) -> bool:
    """Whether the shot project holds a complete analysis of its current inputs.

    The fingerprint stored when its analysis finished must equal the current one,
    and the kept face tracks it made must still be there and readable.
    """
    from vdub_studio.pipeline import graph, stages

    mark = analysis_mark(project)
    if mark.get("fingerprint") != analysis_fingerprint(project) or not graph.stored_summary(project):
        return False
    if stages.load_track(project, "target") is None:
        return False
    return project.dubber is None or stages.load_track(project, "dubber") is not None


# ----------------------------------------------------------------- one shot


def _sentence(exc: BaseException) -> str:
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text if isinstance(exc, VdubError) else f"internal error ({type(exc).__name__}: {text[:300]})"


def run_shot(job: ShotJob, report: Callable[[str, float, str], None] | None = None) -> ShotOutcome:
    """Run one shot's job in this process and say how it went (never raises for the shot's own failure).

    Parameters
    ----------
    job : ShotJob
    report : callable, optional
        ``report(shot, fraction, message)`` as the stages progress.

    Returns
    -------
    ShotOutcome
    """
    from vdub_studio.media._container import decode_threads

    t0, c0 = time.perf_counter(), time.process_time()
    prog = Progress((lambda f, m: report(job.shot, f, m)) if report is not None else None)
    outcome = _run(job, prog)
    return replace(outcome, seconds=time.perf_counter() - t0, pid=os.getpid(), cpu_s=time.process_time() - c0,
                   threads=decode_threads())


def _run(job: ShotJob, prog: Progress) -> ShotOutcome:
    from vdub_studio.core.project import Project

    try:
        proj = Project.load(job.project)
        if job.kind == "analyse":
            return _analyse(proj, job, prog)
        if job.kind == "render":
            from vdub_studio.pipeline.dub import render_project

            n = render_project(proj, Path(job.output), fmt=job.fmt, progress=prog, overwrite=True,
                               provenance=job.provenance)
            return ShotOutcome(job.shot, True, ShotStatus.ANALYSED, frames=n)
        raise ValueError(f"unknown job kind {job.kind!r}")
    except (Cancelled, KeyboardInterrupt):
        raise
    except NoFaceError as exc:
        return ShotOutcome(job.shot, False, ShotStatus.SKIPPED, skip_reason=_sentence(exc))
    except Exception as exc:  # noqa: BLE001 - one shot's failure is recorded on it, never stops the reel
        return ShotOutcome(job.shot, False, ShotStatus.NEEDS_REVIEW, error=_sentence(exc))


def _analyse(proj, job: ShotJob, prog: Progress) -> ShotOutcome:
    from vdub_studio.pipeline.dub import analyse

    analyse(proj, progress=prog)
    proj.cache_dir.mkdir(parents=True, exist_ok=True)
    atomic_write_text(proj.cache_dir / MARK_FILE, json.dumps({"fingerprint": analysis_fingerprint(proj)}))
    return ShotOutcome(job.shot, True, _analysed_status(proj.folder))


# ----------------------------------------------------------------- Ray


#: A task reports its shot's progress when it has moved this much, or after this many seconds.
PROGRESS_STEP, PROGRESS_EVERY_S = 0.02, 1.0
#: The thread-count variables of the numeric libraries (OpenMP, OpenBLAS, MKL, numba), set for a worker.
LIBRARY_THREADS_ENV = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")


def thread_budget(workers: int, cores: int | None = None) -> int:
    """The threads each of ``workers`` tasks sharing ``cores`` cores may keep busy: ``max(1, cores // workers)``.

    Examples
    --------
    >>> thread_budget(2, 2), thread_budget(1, 2), thread_budget(3, 8), thread_budget(4, 2)
    (1, 2, 2, 1)
    """
    cores = (os.cpu_count() or 1) if cores is None else int(cores)
    return max(1, cores // max(int(workers), 1))


def worker_env(threads: int) -> dict[str, str]:
    """The environment of a worker with a budget of ``threads``: its decoders' and numeric libraries' threads.

    Set when the worker process starts (Ray's ``runtime_env``), before those
    libraries are loaded. MediaPipe's graph has no such setting in its Python
    API (its inference runs on one thread on a desktop). Encoders keep their own
    count: their output depends on it (see
    :func:`~vdub_studio.media._container.decode_threads`).
    """
    from vdub_studio.media._container import THREADS_ENV

    n = str(max(int(threads), 1))
    return {**{k: n for k in LIBRARY_THREADS_ENV}, THREADS_ENV: n}


def _task_options(threads: int) -> dict:
    """Ray options of every task of a run (a shot's, a warm-up's): one CPU each, ``threads`` of budget.

    The warm-up and the shots must share them: Ray keeps a worker process per
    ``runtime_env``, so only then does a shot land on a warmed worker.
    """
    return {"num_cpus": 1, "max_retries": 0, "runtime_env": {"env_vars": worker_env(threads)}}


def run_threads(workers: int, address: str | None) -> int:
    """The thread budget of each task of a run: the local cores shared by ``workers``, or 1 on a cluster
    (where Ray runs one task per CPU of a node)."""
    return 1 if address else thread_budget(workers)


def _remote_run(job: ShotJob):
    """The Ray task: :func:`run_shot`, its progress yielded as it goes (throttled), its outcome last.

    A streaming generator: the driver reads each item as soon as it is yielded,
    and the task never waits for the driver (a progress queue's actor call
    blocks the task, and Ray counts a blocked task's CPU as free and starts
    another task on a new, cold worker beside it). The shot runs on a thread
    of this worker, so that this generator can hand its progress on meanwhile.
    """
    import queue as queue_mod
    import threading

    reports: queue_mod.SimpleQueue = queue_mod.SimpleQueue()
    result: list = []

    def work() -> None:
        try:
            result.append(run_shot(job, lambda shot, f, message: reports.put((shot, f, message))))
        except BaseException as exc:  # noqa: BLE001 - handed to the task's own thread, raised there
            result.append(exc)
        finally:
            reports.put(None)

    th = threading.Thread(target=work, name=f"vdub-shot-{job.shot}", daemon=True)
    th.start()
    last_f, last_t = -1.0, 0.0
    while True:
        try:
            item = reports.get(timeout=PROGRESS_EVERY_S)
        except queue_mod.Empty:
            if th.is_alive():
                continue
            break
        if item is None:
            break
        now = time.monotonic()
        if item[1] - last_f >= PROGRESS_STEP or now - last_t >= PROGRESS_EVERY_S:
            last_f, last_t = item[1], now
            yield item
    th.join(timeout=PROGRESS_EVERY_S)
    if not result:
        raise RuntimeError(f"the analysis thread of {job.shot} ended without an outcome")
    if isinstance(result[0], BaseException):
        raise result[0]
    yield result[0]


def longest_first(jobs: list[ShotJob], work: dict[str, float]) -> list[ShotJob]:
    """The jobs in the order a batch sends them: the most work first (ties: the reel's order).

    With fewer workers than shots, a long shot sent last keeps one worker busy
    while the others have finished; sent first, the short ones fill in beside it.

    Examples
    --------
    >>> jobs = [ShotJob("a", "/a"), ShotJob("b", "/b"), ShotJob("c", "/c")]
    >>> [j.shot for j in longest_first(jobs, {"a": 150, "b": 190, "c": 150})]
    ['b', 'a', 'c']
    """
    return sorted(jobs, key=lambda j: -float(work.get(j.shot, 0.0)))


def job_work(job: ShotJob) -> float:
    """How much work a job is, in frames: the frames its analysis tracks (actor and dubber), or renders.

    0 when the shot's project or media cannot be read (its task will say why).
    """
    from vdub_studio.core.project import Project
    from vdub_studio.media import probe

    try:
        proj = Project.load(job.project, check_media=False)
        paths = [proj.target_path()]
        if job.kind == "analyse" and proj.dubber is not None:
            paths.append(proj.dubber_path())
        return float(sum(probe(p).timeline_frames for p in paths))
    except (VdubError, OSError, ValueError):
        return 0.0


def ray_available() -> bool:
    """Whether shots can run on Ray here.

    Ray starts its workers as Python processes, which a frozen build (the PyInstaller
    bundle, docs/install.md) cannot do, and it may not be installed. Without it a reel
    runs in this process, one shot after another (``workers=0``).
    """
    import importlib.util
    import sys

    return not getattr(sys, "frozen", False) and importlib.util.find_spec("ray") is not None


def local_workers(workers: int, address: str | None) -> tuple[int, str | None]:
    """The workers a run can have here, and a note when that is fewer than asked.

    Raises
    ------
    VdubError
        When ``address`` asks to join a Ray cluster and Ray is not available.
    """
    if workers <= 0 and address is None or ray_available():
        return workers, None
    if address is not None:
        raise VdubError(f"joining the Ray cluster at {address} needs Ray, which this build of VDub Studio does "
                        "not include; run the reel from an installation with Ray (docs/install.md)")
    return 0, ("Ray is not part of this build of VDub Studio: the shots run one after another in this process "
               "(--workers 0)")


class RayRuntime:
    """A Ray runtime for one run: started here (and shut down at the end), joined, or already running.

    Parameters
    ----------
    workers : int
        CPUs of a local runtime (one task per CPU).
    address : str, optional
        Join this cluster (``"auto"``, ``"ray://host:10001"``, ``"host:6379"``) instead.

    Use as a context manager. A runtime that was already initialised in this
    process (a test's, the editor's) is used as it is and left running.
    """

    def __init__(self, workers: int, address: str | None = None) -> None:
        self.workers, self.address, self.started, self.start_s = int(workers), address, False, 0.0
        self._before: set[int] = set()
        self.signal: int | None = None   #: a SIGTERM/SIGHUP that arrived during the run

    def __enter__(self) -> "RayRuntime":
        import ray

        if ray.is_initialized():
            return self
        import signal
        import threading

        import psutil

        t0 = time.perf_counter()
        before = {p.pid for p in psutil.Process().children(recursive=True)}
        opts = dict(include_dashboard=False, log_to_driver=False, configure_logging=False)
        main = threading.current_thread() is threading.main_thread()
        term = signal.getsignal(signal.SIGTERM) if main else None
        self.signal = None
        try:
            if self.address:
                ray.init(address=self.address, **opts)
            else:
                ray.init(num_cpus=self.workers, object_store_memory=OBJECT_STORE_BYTES, **opts)
        except BaseException as exc:   # a failed or interrupted start: what it had started goes too
            self._abandon(before)
            if isinstance(exc, (ConnectionError, RuntimeError, ValueError)):
                where = f"the Ray cluster at {self.address}" if self.address else "a local Ray runtime"
                raise VdubError(f"cannot start {where}: {' '.join(str(exc).split())[:200]}") from None
            raise
        finally:
            if main and term is not None:  # ray.init installs its own SIGTERM handler; the caller's stays
                signal.signal(signal.SIGTERM, term)
        if main:
            self._relay_signals()
        self.started, self._before = True, before
        self.start_s = time.perf_counter() - t0
        return self

    def _relay_signals(self) -> None:
        """Remember a SIGTERM or SIGHUP the caller's handler turns into an exception.

        Ray turns any exception raised by a signal handler while it waits into a
        plain ``KeyboardInterrupt``; :meth:`__exit__` raises the caller's own
        again once the runtime is down (the command line's "stopped by SIGTERM").
        """
        import signal

        self._handlers = {}
        for sig in (signal.SIGTERM, getattr(signal, "SIGHUP", None)):
            handler = signal.getsignal(sig) if sig is not None else None
            if not callable(handler):
                continue
            self._handlers[sig] = handler

            def relay(signum, frame, handler=handler):
                self.signal = signum
                handler(signum, frame)

            signal.signal(sig, relay)

    def _restore_signals(self) -> None:
        import signal

        for sig, handler in getattr(self, "_handlers", {}).items():
            with contextlib.suppress(ValueError, OSError):
                signal.signal(sig, handler)
        self._handlers = {}

    def __exit__(self, exc_type, exc, tb) -> None:
        handlers = dict(getattr(self, "_handlers", {}))
        try:
            self._shutdown()
        finally:
            self._restore_signals()
        if exc_type is not None and issubclass(exc_type, KeyboardInterrupt) and self.signal in handlers:
            handlers[self.signal](self.signal, None)   # raises the caller's exception for that signal

    def _shutdown(self) -> None:
        if self.started:
            import psutil
            import ray

            # the local runtime's processes (gcs, raylet, its agents and workers), to see they all go
            mine = [] if self.address else [p for p in psutil.Process().children(recursive=True)
                                            if p.pid not in self._before]
            try:
                ray.shutdown()
            finally:
                self.started = False
                stop_processes(mine)

    def _abandon(self, before: set[int]) -> None:
        import psutil
        import ray

        started = [p for p in psutil.Process().children(recursive=True) if p.pid not in before]
        try:
            with contextlib.suppress(Exception):
                ray.shutdown()
        finally:
            stop_processes(started)


def stop_processes(procs, *, grace_s: float = SHUTDOWN_GRACE_S) -> list[int]:
    """Wait ``grace_s`` for the processes a runtime started to end; terminate, then kill, the rest.

    ``ray.shutdown`` stops the runtime's own processes, but an agent that was still
    starting when the run was interrupted can outlive its raylet. Only the given
    processes (``psutil.Process`` objects, which know their start time, so a
    reused pid is never touched) are signalled. Returns the pids that had to be stopped.
    """
    import psutil

    _, alive = psutil.wait_procs(procs, timeout=grace_s)
    for p in alive:
        with contextlib.suppress(psutil.Error):
            p.terminate()
    _, alive2 = psutil.wait_procs(alive, timeout=grace_s)
    for p in alive2:
        with contextlib.suppress(psutil.Error):
            p.kill()
    psutil.wait_procs(alive2, timeout=grace_s)
    return [p.pid for p in alive]


def _warm_worker(hold_s: float) -> int:
    """Import the analysis path and load the compiled kernels in this worker (see :func:`warm_workers`)."""
    import importlib

    from vdub_studio.pipeline.warmup import warm_up_kernels

    for name in ("vdub_studio.pipeline.dub", "vdub_studio.capture.track", "mediapipe"):
        importlib.import_module(name)
    warm_up_kernels()
    time.sleep(hold_s)   # held so that the other warm-up tasks land on the other workers
    return os.getpid()


def warm_workers(workers: int, *, hold_s: float = 0.5) -> tuple[float, int]:
    """Start and warm ``workers`` Ray workers: the imports and kernels a worker's first shot would load.

    A worker pays this once, on its first shot; a process that has already run
    a shot (``reel new`` runs the face survey in-process) has paid it. Warming
    the workers first lets a run, or a benchmark, compare the shots' own work.
    Returns the seconds it took and the number of distinct workers warmed.
    """
    import ray

    t0 = time.perf_counter()
    task = ray.remote(_warm_worker).options(**_task_options(run_threads(workers, None)))
    pids = ray.get([task.remote(hold_s) for _ in range(max(int(workers), 1))], timeout=600)
    return time.perf_counter() - t0, len(set(pids))


def _run_ray(jobs: list[ShotJob], on_outcome, on_event, cancel: Progress, threads: int) -> None:
    """Send the jobs (the most work first) to Ray and hand on what each task yields as it arrives."""
    import ray

    task = ray.remote(_remote_run).options(**_task_options(threads))
    work = {j.shot: job_work(j) for j in jobs}
    running = {task.remote(job): job for job in longest_first(jobs, work)}
    try:
        while running:
            cancel.check()
            ready, _ = ray.wait(list(running), num_returns=1, timeout=POLL_S)
            for gen in ready:
                job = running[gen]
                try:
                    item = ray.get(next(gen))
                except StopIteration:   # ended without an outcome (it yields one last, or raises)
                    running.pop(gen)
                    on_outcome(ShotOutcome(job.shot, False, ShotStatus.NEEDS_REVIEW,
                                           error="its task ended without saying how the shot went"))
                    continue
                except ray.exceptions.RayError as exc:  # the worker died (killed, out of memory)
                    running.pop(gen)
                    on_outcome(ShotOutcome(job.shot, False, ShotStatus.NEEDS_REVIEW,
                                           error=f"its worker stopped: {' '.join(str(exc).split())[:200]}"))
                    continue
                if isinstance(item, ShotOutcome):
                    running.pop(gen)
                    on_outcome(item)
                else:
                    on_event(ReelEvent(item[0], "progress", item[1], item[2]))
    finally:
        for gen in running:  # cancelled or failed driver: stop what still runs
            with contextlib.suppress(Exception):
                ray.cancel(gen, force=True)


def _run_local(jobs: list[ShotJob], on_outcome, on_event, cancel: Progress) -> None:
    for job in jobs:
        cancel.check()
        on_outcome(run_shot(job, lambda s, f, m: on_event(ReelEvent(s, "progress", f, m))))


# ----------------------------------------------------------------- the reel


def analysis_jobs(reel: Reel, shots: list[str] | None = None) -> tuple[list[ShotJob], list[str]]:
    """The shots of ``reel`` to analyse (all but the skipped ones, or those named), and those already done."""
    from vdub_studio.core.project import Project

    todo, kept = [], []
    for s in reel.shots:
        if (shots is not None and s.name not in shots) or s.status is ShotStatus.SKIPPED:
            continue
        folder = reel.shot_project(s)
        try:
            done = analysis_done(Project.load(folder, check_media=False))
        except VdubError:
            done = False
        (kept if done else todo).append(s.name)
    jobs = [ShotJob(name, str(reel.shot_project(name).resolve())) for name in todo]
    return jobs, kept


def run_reel(reel: Reel, jobs: list[ShotJob], *, workers: int = 2, address: str | None = None,
             kept: list[str] = (), on_event: Callable[[ReelEvent], None] | None = None,
             progress: Progress | None = None) -> RunSummary:
    """Run ``jobs`` on Ray (or in this process with ``workers=0``), recording each outcome in the reel.

    Parameters
    ----------
    reel : Reel
        Saved after every outcome.
    jobs : list of ShotJob
    workers : int
        Parallel tasks of a local runtime; 0 runs the jobs here, in order.
    address : str, optional
        An existing Ray cluster to run on.
    kept : list of str
        Shots whose results are already valid (reported, not run).
    on_event : callable, optional
        Receives every :class:`ReelEvent`.
    progress : Progress, optional
        Its cancellation stops the run.

    Returns
    -------
    RunSummary

    Raises
    ------
    Cancelled, KeyboardInterrupt
        After the running tasks were stopped and the finished ones saved.
    """
    on_event = on_event or (lambda _e: None)
    cancel = progress or null_progress()
    summary = RunSummary(ran=[j.shot for j in jobs], kept=list(kept))
    total = len(jobs)
    t0 = time.perf_counter()
    for name in kept:
        on_event(ReelEvent(name, "kept", 1.0, "its results are valid: not run again"))

    kinds = {j.shot: j.kind for j in jobs}

    def on_outcome(outcome: ShotOutcome) -> None:
        summary.outcomes[outcome.shot] = outcome
        changes: dict = {"error": outcome.error}
        if kinds[outcome.shot] == "analyse" or not outcome.ok:   # a render that worked leaves the status
            changes["status"] = outcome.status
        if outcome.skip_reason:
            changes["skip_reason"] = outcome.skip_reason
        reel.commit_shot(outcome.shot, **changes)   # the editor may have approved another shot meanwhile
        if not outcome.ok and outcome.status is not ShotStatus.SKIPPED:
            summary.failed.append(outcome.shot)
        finished = len(summary.outcomes)
        on_event(ReelEvent(outcome.shot, "done" if outcome.ok else "failed", 1.0,
                           outcome.error or outcome.skip_reason or outcome.status.value, outcome))
        on_event(ReelEvent(None, "progress", finished / total if total else 1.0, f"{finished} of {total} shots"))

    for job in jobs:
        on_event(ReelEvent(job.shot, "started", 0.0, "queued"))
    if jobs:
        if workers <= 0 and address is None:
            _run_local(jobs, on_outcome, on_event, cancel)
        else:
            with RayRuntime(max(workers, 1), address):
                _run_ray(jobs, on_outcome, on_event, cancel, run_threads(max(workers, 1), address))
    summary.seconds = time.perf_counter() - t0
    return summary


def _analysed_status(folder: Path) -> ShotStatus:
    from vdub_studio.core.project import Project
    from vdub_studio.pipeline.graph import stored_summary

    warnings = stored_summary(Project.load(folder, check_media=False)).get("warnings", [])
    return ShotStatus.NEEDS_REVIEW if warnings else ShotStatus.ANALYSED


def analyse_reel(reel: Reel, *, workers: int = 2, address: str | None = None, shots: list[str] | None = None,
                 on_event=None, progress: Progress | None = None) -> RunSummary:
    """Analyse every shot of the reel that is not skipped and not already analysed (see :func:`run_reel`)."""
    jobs, kept = analysis_jobs(reel, shots)
    for job in jobs:   # said to be analysed, but its results are gone or no longer match its inputs
        if reel.shot(job.shot).status is not ShotStatus.PENDING:
            reel.commit_shot(job.shot, status=ShotStatus.PENDING)
    for name in kept:  # complete for its inputs (a run killed before it said so, a face set back): say so
        if reel.shot(name).status is ShotStatus.PENDING:
            reel.commit_shot(name, status=_analysed_status(reel.shot_project(name)), error="")
    return run_reel(reel, jobs, workers=workers, address=address, kept=kept, on_event=on_event, progress=progress)


def render_path(reel: Reel, shot: str, fmt: str) -> Path:
    """Where a shot's render in ``fmt`` goes: ``renders/NAME`` (a PNG sequence folder), ``.mov`` or ``.mp4``."""
    from vdub_studio.media.encode import FORMAT_SUFFIXES

    return reel.shot_render(shot, FORMAT_SUFFIXES[fmt][0] if fmt != "png" else "")


def render_jobs(reel: Reel, *, fmt: str = "png", provenance: bool = True, shots: list[str] | None = None) -> list[ShotJob]:
    """A render job for every shot that is analysed (or approved, or needs review but has no error)."""
    jobs = []
    for s in reel.shots:
        if shots is not None and s.name not in shots:
            continue
        if s.status in (ShotStatus.SKIPPED, ShotStatus.PENDING) or s.error:
            continue
        jobs.append(ShotJob(s.name, str(reel.shot_project(s).resolve()), "render",
                            str(render_path(reel, s.name, fmt).resolve()), fmt, provenance))
    return jobs


def render_reel(reel: Reel, *, fmt: str = "png", workers: int = 2, address: str | None = None,
                provenance: bool = True, shots: list[str] | None = None, on_event=None,
                progress: Progress | None = None) -> RunSummary:
    """Render every analysed shot into ``renders/`` of the reel, in parallel (see :func:`run_reel`)."""
    (reel.folder / "renders").mkdir(exist_ok=True)
    jobs = render_jobs(reel, fmt=fmt, provenance=provenance, shots=shots)
    return run_reel(reel, jobs, workers=workers, address=address, on_event=on_event, progress=progress)
