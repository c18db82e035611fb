"""TextGrid exchange of a project: words, phones and lip events on the target timeline.

Words and phones come from the alignment of the dubbed audio (on the dub's own
clock) shifted by the dubber offset, so every tier lines up with the target's
frames, as the editor's timeline shows them.
"""

from __future__ import annotations

from pathlib import Path

from vdub_studio.core.errors import SpeechError
from vdub_studio.core.project import Project
from vdub_studio.media import probe
from vdub_studio.pipeline.dub import dub_start
from vdub_studio.pipeline.motion import dub_alignment
from vdub_studio.speech.align import Segment
from vdub_studio.speech.textgrid import read_textgrid, write_textgrid


def _shifted_alignment(project: Project):
    try:
        al = dub_alignment(project)
    except SpeechError:
        return [], []
    off = dub_start(project)   # the alignment is on the dub's own clock

    def shift(segs):
        return [Segment(s.start + off, s.end + off, s.label) for s in segs if s.end + off > 0]

    return shift(al.words), shift(al.phones)


def export_events(project: Project, path: str | Path, *, overwrite: bool = True) -> Path:
    """Write the project's words, phones and events to a TextGrid (atomically)."""
    words, phones = _shifted_alignment(project)
    duration = probe(project.target_path()).duration
    duration = max([duration] + [s.end for s in words + phones] + [e.end for e in project.events])
    write_textgrid(path, words=words, phones=phones, events=project.events, duration=duration, replace=overwrite)
    return Path(path)


def import_events(project: Project, path: str | Path, *, warn=None) -> int:
    """Replace the project's events with a TextGrid's and save the project; return how many.

    A TextGrid without an events tier is refused (it would wipe every event).
    Events that start after the shot are dropped and events that run past it
    are clipped, each told through ``warn(sentence)``.
    """
    _, _, events = read_textgrid(path, require_events=True)
    duration = probe(project.target_path()).duration
    kept, dropped, clipped = [], 0, 0
    for ev in events:
        if ev.start >= duration or ev.end <= 0:
            dropped += 1
        elif ev.start < 0 or ev.end > duration:
            kept.append(ev.with_(start=max(ev.start, 0.0), end=min(ev.end, duration)))
            clipped += 1
        else:
            kept.append(ev)
    if not kept:  # importing would wipe every event of the project
        where = f"; all {dropped} lie outside the {duration:.3f} s shot" if dropped else ""
        raise SpeechError(f"{path} holds no events to import{where}; the project's events were kept")
    if (dropped or clipped) and warn is not None:
        warn(f"{path}: {dropped} event(s) outside the {duration:.3f} s shot were dropped and {clipped} clipped to it")
    project.events = sorted(kept, key=lambda e: (e.start, e.end))
    project.save()
    return len(kept)
