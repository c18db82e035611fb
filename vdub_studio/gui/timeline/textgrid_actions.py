"""TextGrid import and export for the editor, using the speech layer's reader and writer.

Import replaces every event in ONE undo step (a macro of delete and add
commands), so an unwanted import is a single Ctrl+Z away.
"""

from __future__ import annotations

from pathlib import Path

from vdub_studio.core.commands import AddEventCommand, DeleteEventCommand
from vdub_studio.core.errors import VdubError
from vdub_studio.core.progress import Progress, null_progress
from vdub_studio.speech.align import Segment
from vdub_studio.speech.textgrid import read_textgrid, write_textgrid


def textgrid_problem(path: Path, exc: Exception) -> str:
    """One sentence for the editor about a TextGrid that could not be imported (the parser's words stay out)."""
    name = Path(path).name
    text = str(exc)
    if "not a readable TextGrid" in text:
        return f"{name} could not be read as a TextGrid: it is damaged or not a Praat TextGrid. Nothing was changed."
    if "not found" in text:
        return f"{name} was not found. Nothing was changed."
    return f"{name} could not be imported: {text.rstrip('.')}. Nothing was changed."


def import_textgrid(path: Path, controller) -> tuple[list, list]:
    """Read ``path``; replace the project's events through ``controller``; return (words, phones).

    A TextGrid without events (an aligner's words and phones) leaves the events as they are.

    Raises
    ------
    VdubError
        With a sentence for the editor (:func:`textgrid_problem`) when the file cannot be read.
    """
    try:
        words, phones, events = read_textgrid(path)
    except VdubError as exc:
        raise type(exc)(textgrid_problem(path, exc)) from None
    if not events:   # words and phones only (an aligner's output): the events stay as they are
        return list(words), list(phones)
    stack = controller.stack
    stack.beginMacro(f"Import {Path(path).name}")
    try:
        for e in list(controller.doc.events):
            controller.push(DeleteEventCommand(e.id))
        for e in events:
            controller.push(AddEventCommand(e))
        controller.wait()  # background edits join the macro when they are applied
    finally:
        stack.endMacro()
    return list(words), list(phones)


def export_textgrid(path: Path, events, words, phones, duration: float, progress: Progress | None = None) -> Path:
    """Write events, words and phones to ``path`` (atomically, by the speech layer)."""
    progress = progress or null_progress()
    progress.update(0, 1, "writing TextGrid")

    def segs(items):
        out = []
        for s in items:
            if isinstance(s, (tuple, list)):
                out.append(Segment(float(s[0]), float(s[1]), str(s[2])))
            else:
                out.append(s)
        return out

    write_textgrid(path, words=segs(words), phones=segs(phones), events=list(events),
                   duration=max(float(duration), max((e.end for e in events), default=0.0)))
    progress.update(1, 1, "TextGrid written")
    return Path(path)
