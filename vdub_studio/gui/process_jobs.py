"""Long jobs in a child process, so that the GUI thread never waits for the GIL.

Measured (``bench ui``): several analysis stages hold the GIL for up to 1.4 s
(phone recognition in pocketsphinx, audio preparation, enforcement), which a
worker *thread* turns into frozen windows. A child process runs the stage on
the project instead; its results land in the project's stage cache, and the
editor's own Session then loads them from there in about two seconds without
long stalls. Cancel sets the child's event and terminates it if it has not
stopped within a quarter of a second.

This module imports no Qt: the child process must start light.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import queue as queue_mod
from pathlib import Path

from vdub_studio.core.errors import Cancelled, VdubError
from vdub_studio.core.progress import Progress

POLL_S = 0.05
GRACE_S = 0.25
CHILD_NICENESS = 10


def _child(kind: str, folder: str, recover: bool, args: tuple, q, cancel) -> None:
    """Entry point of the child: open the project, run one job, report through ``q``."""
    try:
        # A background job yields the CPU to the editor: on two cores a busy child
        # otherwise starves the GUI thread for 200 ms at a time.
        os.nice(CHILD_NICENESS)
    except (AttributeError, OSError):
        pass
    try:
        from vdub_studio.pipeline.session import Session

        session = Session.open(folder, recover=recover)
        prog = Progress(callback=lambda f, m: q.put(("progress", f, m)), cancel_event=cancel)
        if kind == "analyse":   # the editor's session adopts the motion; it applies the events itself
            session.analyse(prog, apply_events=False)
            q.put(("done", session.analysis_handoff()))
        elif kind == "export":
            out, fmt, frame_range, crf, burn_in, provenance = (tuple(args) + (None, None, False, True))[:6]
            q.put(("done", session.export(Path(out), fmt, prog, frame_range=frame_range, crf=crf,
                                          burn_in=bool(burn_in), provenance=provenance)))
        elif kind == "metrics":
            q.put(("done", quality_figures(session, prog)))
        else:
            q.put(("error", f"unknown job kind {kind!r}"))
    except Cancelled:
        q.put(("cancelled", None))
    except VdubError as exc:
        q.put(("error", str(exc)))
    except Exception as exc:  # report anything else as a failure the user can read
        q.put(("error", f"{type(exc).__name__}: {exc}"))


def quality_figures(session, progress: Progress) -> dict:
    """The quality figures of the session's current composite: the session's own (video- or audio-driven)."""
    if not session.analysed:
        raise VdubError("analyse the project before computing its quality figures")
    return session.metrics(progress)


def run_in_process(kind: str, project, args: tuple, progress: Progress, *, unsaved: bool = True):
    """Run job ``kind`` ("analyse", "export" or "metrics") on ``project`` in a child process.

    Unsaved edits (``unsaved=True``) reach the child through the project's
    autosave, which is also the crash-recovery point they deserve. Raises
    :class:`Cancelled` when ``progress`` is cancelled, :class:`VdubError` when
    the child fails.
    """
    recover = bool(unsaved)
    if recover:
        project.autosave()
    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    cancel = ctx.Event()
    proc = ctx.Process(target=_child, args=(kind, str(project.folder), recover, args, q, cancel), daemon=True)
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
        proc.join(GRACE_S)
        raise
    finally:
        if proc.is_alive():
            proc.terminate()
        proc.join(2.0)
        q.close()
        q.join_thread()
