"""Terminal progress bars for long steps, wired to :class:`~vdub_studio.core.progress.Progress`."""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Iterator

from tqdm import tqdm

from vdub_studio.core.progress import Progress


@contextlib.contextmanager
def progress_bar(label: str, *, quiet: bool = False) -> Iterator[Progress]:
    """A :class:`Progress` drawing a tqdm bar on stderr while the block runs.

    Ctrl-C inside the block cancels through the progress object's event, so a
    stage stops at its next update and cleans up (no partial output).
    """
    if quiet:
        yield Progress()
        return
    bar = tqdm(total=1000, desc=label, unit="", leave=True, file=sys.stderr,
               bar_format="{desc}: {percentage:3.0f}%|{bar}| {elapsed}<{remaining} {postfix}",
               dynamic_ncols=True, mininterval=0.2)

    def report(frac: float, message: str) -> None:
        n = int(round(frac * 1000))
        if n > bar.n:
            bar.update(n - bar.n)
        if message:
            bar.set_postfix_str(message, refresh=False)

    prog = Progress(report)
    try:
        yield prog
        if bar.n < 1000:
            bar.update(1000 - bar.n)
    finally:
        bar.close()
