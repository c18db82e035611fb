"""Long jobs in a child process, so that the editor's GUI thread never waits for the GIL.

Measured (``bench ui``): several analysis stages hold the GIL for up to 1.4 s
(phone recognition in pocketsphinx, audio preparation, enforcement), which a
worker *thread* turns into frozen windows. A child process runs the job on the
project instead and sends its result back: an analysis returns everything it
computed (:class:`~vdub_studio.pipeline.editing.AnalysisHandoff`: tracks,
motion, appearance, summary), which the editor's own Session adopts without
reading or computing anything again. The child computes from the document
snapshot the editor took when the job was asked for (pickled across, so it
is the same value), never from a file the editor may have saved since. Cancel sets the child's event,
waits (a quarter of a second at most) for the child to say it stopped, by then having removed its
partial output, and terminates what is left of it (the interpreter's exit), collected on a daemon thread.

Qt-free, like the whole pipeline; the editor's job panel runs
:func:`run_in_process` on a worker thread. This module imports only ``core``
at its top: the child imports it first, renices itself, and only then imports
the pipeline (8.8-12 s of imports on a loaded two-core machine, 2026-12-18),
which at full priority starved the editor's GUI thread (``bench ui``: edit and
analysis stalls of 0.7-0.8 s against 0.13-0.2 s).
"""

from __future__ import annotations

import multiprocessing as mp
import os
import queue as queue_mod
import threading
import time
from dataclasses import dataclass
from pathlib import Path

from vdub_studio.core.errors import Cancelled, VdubError
from vdub_studio.core.progress import Progress
from vdub_studio.core.project import Project, ProjectSnapshot

#: The jobs a child process runs.
JOB_KINDS = ("analyse", "export", "metrics")


@dataclass(frozen=True)
class ExportRequest:
    """What an export job writes (the arguments of :meth:`Session.export`)."""

    output: str
    fmt: str = "mp4"
    frame_range: tuple[int, int | None] | None = None
    crf: int | None = None
    burn_in: bool = False
    provenance: bool = True

POLL_S = 0.05
GRACE_S = 0.25
#: How long a terminated child is given to exit before it is killed (on the reaper thread).
REAP_S = 5.0
CHILD_NICENESS = 10


def _child(kind: str, folder: str, doc: ProjectSnapshot, request: ExportRequest | None, q, cancel) -> None:
    """Entry point of the child: open the project holding ``doc``, run one job, report through ``q``."""
    try:
        # A background job yields the CPU to the editor: on two cores a busy child
        # otherwise starves the GUI thread for 200 ms at a time.
        os.nice(CHILD_NICENESS)
    except (AttributeError, OSError):
        pass
    try:
        from vdub_studio.pipeline.session import Session   # after the renice: see the module's docstring

        session = Session(Project.of(folder, doc))
        prog = Progress(callback=lambda f, m: q.put(("progress", f, m)), cancel_event=cancel)
        if kind == "analyse":   # the editor's session adopts the results; it applies the events itself
            session.analyse(prog, apply_events=False, until="appearance")
            q.put(("done", session.analysis_handoff()))
        elif kind == "export":
            r = request
            q.put(("done", session.export(Path(r.output), r.fmt, prog, frame_range=r.frame_range, crf=r.crf,
                                          burn_in=r.burn_in, provenance=r.provenance)))
        else:
            q.put(("done", session.metrics(prog)))
    except Cancelled:
        q.put(("cancelled", None))
    except VdubError as exc:
        q.put(("error", str(exc)))
    except Exception as exc:  # report anything else as a failure the user can read
        q.put(("error", f"{type(exc).__name__}: {exc}"))


def _await_stop(q, proc, grace_s: float) -> None:
    """Wait (up to ``grace_s``) for a cancelled child to say it stopped: it has removed its partial output then.

    What is left of the child after that is the interpreter's exit, which the
    caller cuts short (``terminate``) instead of waiting for it.
    """
    deadline = time.monotonic() + grace_s
    while (left := deadline - time.monotonic()) > 0 and proc.is_alive():
        try:
            msg = q.get(timeout=min(left, POLL_S))
        except queue_mod.Empty:
            continue
        if msg[0] != "progress":
            return


def _reap(proc) -> None:
    proc.join(REAP_S)
    if proc.is_alive():
        proc.kill()
        proc.join(1.0)


def _reap_later(proc) -> None:
    """Collect a terminated child on a daemon thread: its exit is not the job's to wait for.

    A child that has reported its end has nothing left to do but exit, which
    frees a few hundred megabytes at its low priority: measured at 0.5 s on a
    loaded two-core machine (``bench ui`` ``cancel_ms``, docs/benchmarks.md).
    """
    threading.Thread(target=_reap, args=(proc,), name="vdub-job-reaper", daemon=True).start()


def run_in_process(kind: str, folder: str | Path, doc: ProjectSnapshot, progress: Progress, *,
                   request: ExportRequest | None = None, unsaved: bool = True):
    """Run job ``kind`` (one of :data:`JOB_KINDS`) on the project in ``folder`` holding ``doc``, in a child process.

    An analysis returns an :class:`~vdub_studio.pipeline.editing.AnalysisHandoff`,
    an export (``request`` says what) the number of frames written, the metrics
    their figures. The child works on ``doc`` (a snapshot taken on the
    editor's GUI thread). Unsaved edits (``unsaved=True``) are also written to
    the project's autosave, the crash-recovery point they deserve.

    Raises
    ------
    ValueError
        For an unknown ``kind``, or an export without its ``request``.
    Cancelled
        When ``progress`` is cancelled.
    VdubError
        When the child fails.
    """
    if kind not in JOB_KINDS:
        raise ValueError(f"kind must be one of {', '.join(JOB_KINDS)}; got {kind!r}")
    if (kind == "export") != (request is not None):
        raise ValueError("an export job needs its request, and only an export job takes one")
    if unsaved:
        Project.of(folder, doc).autosave()
    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    cancel = ctx.Event()
    proc = ctx.Process(target=_child, args=(kind, str(folder), doc, request, q, cancel), daemon=True)
    proc.start()
    try:
        while True:
            try:
                msg = q.get(timeout=POLL_S)
            except queue_mod.Empty:
                progress.check()
                if not proc.is_alive() and q.empty():
                    raise VdubError(f"the {kind} process stopped unexpectedly (exit code {proc.exitcode})")
                continue
            tag = msg[0]
            if tag == "progress":
                progress.update(msg[1], None, msg[2])
            elif tag == "done":
                return msg[1]
            elif tag == "cancelled":
                raise Cancelled()
            else:
                raise VdubError(msg[1])
    except Cancelled:
        cancel.set()
        _await_stop(q, proc, GRACE_S)
        raise
    finally:
        if proc.is_alive():
            proc.terminate()
            _reap_later(proc)
        else:
            proc.join(2.0)
        q.close()
        q.join_thread()


#: Seconds a cancelled reel batch gets to stop its Ray tasks and runtime before its process is stopped.
REEL_GRACE_S = 30.0
#: The batches :func:`run_reel_batch` runs.
REEL_KINDS = ("analyse", "render")


def _reel_child(kind: str, folder: str, workers: int, shots: list[str] | None, q, cancel) -> None:
    """Entry point of a reel batch's child: the Ray driver of :mod:`~vdub_studio.pipeline.reel_batch`."""
    try:
        os.nice(CHILD_NICENESS)
    except (AttributeError, OSError):
        pass
    try:
        from vdub_studio.core.reel import Reel
        from vdub_studio.pipeline.reel_batch import ReelEvent, analyse_reel, local_workers, render_reel

        workers, note = local_workers(workers, None)   # a build without Ray runs the shots here, and says so
        if note:
            q.put(("event", ReelEvent(None, "progress", 0.0, note)))
        reel = Reel.load(folder)
        prog = Progress(cancel_event=cancel)
        run = analyse_reel if kind == "analyse" else render_reel
        q.put(("done", run(reel, workers=workers, shots=shots, on_event=lambda e: q.put(("event", e)),
                           progress=prog)))
    except (Cancelled, KeyboardInterrupt):
        q.put(("cancelled", None))
    except VdubError as exc:
        q.put(("error", str(exc)))
    except Exception as exc:  # report anything else as a failure the user can read
        q.put(("error", f"{type(exc).__name__}: {exc}"))


def run_reel_batch(kind: str, folder: str | Path, progress: Progress, *, workers: int = 2,
                   shots: list[str] | None = None, on_event=None):
    """Analyse or render a reel's shots on Ray from a child process; return its ``RunSummary``.

    The child is the batch's driver (:func:`~vdub_studio.pipeline.reel_batch.analyse_reel`
    or ``render_reel``): it starts the local Ray runtime, records each outcome in
    ``reel.json`` and sends every :class:`~vdub_studio.pipeline.reel_batch.ReelEvent`
    here, where ``on_event`` receives it. Why a child: Ray starts its processes
    with a ``preexec_fn``, which runs Python after ``fork``; in the editor's
    process another thread (a decoder) may hold a lock at that moment, and the
    forked process then waits on it for ever (seen: a thumbnail decode). A
    spawned child has no other thread then.

    Cancelling ``progress`` stops the run: the child cancels its tasks and shuts
    its runtime down (what finished is saved). A child that has not ended within
    :data:`REEL_GRACE_S` is stopped, with every process below it.

    Raises
    ------
    ValueError
        For an unknown ``kind``.
    Cancelled
        When ``progress`` is cancelled.
    VdubError
        When the batch as a whole fails (a shot's failure is recorded on its shot instead).
    """
    if kind not in REEL_KINDS:
        raise ValueError(f"kind must be one of {', '.join(REEL_KINDS)}; got {kind!r}")
    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    cancel = ctx.Event()
    proc = ctx.Process(target=_reel_child, args=(kind, str(folder), int(workers), shots, q, cancel), daemon=False)
    proc.start()
    try:
        while True:
            try:
                msg = q.get(timeout=POLL_S)
            except queue_mod.Empty:
                if progress.cancelled and not cancel.is_set():
                    cancel.set()   # the child stops its tasks and its runtime, then says "cancelled"
                if not proc.is_alive() and q.empty():
                    if cancel.is_set():
                        raise Cancelled() from None
                    raise VdubError(f"the reel {kind} process stopped unexpectedly (exit code {proc.exitcode})")
                continue
            tag = msg[0]
            if tag == "event":
                if on_event is not None:
                    on_event(msg[1])
            elif tag == "done":
                return msg[1]
            elif tag == "cancelled":
                raise Cancelled()
            else:
                raise VdubError(msg[1])
    finally:
        cancel.set()
        proc.join(REEL_GRACE_S)
        if proc.is_alive():
            _stop_tree(proc.pid)
        proc.join(5.0)
        q.close()
        q.join_thread()


def _stop_tree(pid: int) -> None:
    """Stop a batch child that did not end, and every process below it (its Ray runtime)."""
    import psutil

    from vdub_studio.pipeline.reel_batch import stop_processes

    try:
        root = psutil.Process(pid)
        below = root.children(recursive=True)
        root.terminate()
    except psutil.Error:
        return
    stop_processes([root, *below], grace_s=2.0)
