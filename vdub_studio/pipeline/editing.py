"""The editing-session protocol: what the editor asks of a session, and what the motion looks like to its views.

:class:`EditingSession` is the one contract between the editor (``gui/``) and
the pipeline. :class:`~vdub_studio.pipeline.session.Session` implements it over
real media; the GUI tests' fake implements it over arrays, and
``tests/gui/test_session_protocol.py`` checks that both agree with it, member
by member (names, parameters, return annotations), so that neither can drift.
The editor calls only these members, never asks whether one exists.

:class:`MotionView` is what the curves panel, the timeline's word and phone
tiers, the 3D view and the mask overlay show of a motion, computed off the GUI
thread by :func:`motion_view`.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from vdub_studio.core.commands import Change, Command, Document, FrameRange, suppressed_spans
from vdub_studio.core.events import LipEvent
from vdub_studio.core.performance import FaceTrack
from vdub_studio.core.progress import Progress
from vdub_studio.core.project import MethodParams, Project, ProjectSnapshot
from vdub_studio.core.timebase import Timebase
from vdub_studio.media import MediaInfo
from vdub_studio.pipeline.graph import ShotState
from vdub_studio.pipeline.motion import MotionResult, merge_with_edits
from vdub_studio.speech.align import SpeechAlignment
from vdub_studio.synthesis.face_model import mouth_mask

#: A word or phone on the target timeline: ``(start_s, end_s, label)``.
Segment = tuple[float, float, str]


@dataclass(frozen=True)
class CurveTables:
    """The curves of a motion as the curves panel draws them.

    Attributes
    ----------
    names : tuple of str
        Blendshape names, the columns of the arrays.
    raw, corrected, final : ndarray, shape (f, 52)
        The dubber's curves on the target timeline, after the rest-pose
        correction and the editor's controls, and after enforcement.
    index : ndarray of int, shape (f,), optional
        The retrieved target frame ``i(t)``.
    energy : dict of str to ndarray, optional
        The retrieval's energy terms per frame (``d_b``, ``d_m``, ``d_f``).
    """

    names: tuple[str, ...]
    raw: np.ndarray
    corrected: np.ndarray
    final: np.ndarray
    index: np.ndarray | None = None
    energy: dict[str, np.ndarray] | None = None


@dataclass(frozen=True)
class MotionView:
    """What the editor's views show of the current motion.

    Attributes
    ----------
    tables : CurveTables
    words, phones : list of (start_s, end_s, label)
        The dub's alignment on the target timeline (empty without one).
    geometry : ndarray, shape (f, 468, 3), optional
        The synthesised canonical mesh per frame (the 3D view).
    mask : ndarray, shape (468,), optional
        The actor's mouth mask per vertex (the mask overlay).
    """

    tables: CurveTables
    words: list[Segment]
    phones: list[Segment]
    geometry: np.ndarray | None = None
    mask: np.ndarray | None = None


@dataclass(frozen=True)
class AnalysisHandoff:
    """What an analysis run in another process hands to the editor's session (picklable).

    Attributes
    ----------
    state : ShotState
        Everything the run computed: the tracks, the motion, the appearance.
    summary : dict
        The run's analysis summary (:func:`~vdub_studio.pipeline.graph.analysis_summary`).
    """

    state: ShotState
    summary: dict


def shift_segments(segments, offset_s: float) -> list[Segment]:
    """Aligned segments (objects with start/end/label) moved by ``offset_s``, as tuples.

    Examples
    --------
    >>> from vdub_studio.speech.align import Segment
    >>> shift_segments([Segment(0.5, 0.7, "B")], 1.0)
    [(1.5, 1.7, 'B')]
    """
    return [(float(s.start) + offset_s, float(s.end) + offset_s, str(s.label)) for s in segments or ()]


def curve_tables(motion: MotionResult) -> CurveTables:
    """Curves, ``i(t)`` and energy terms of a motion."""
    tr = motion.transfer
    r = motion.retrieval
    return CurveTables(tuple(tr.names), tr.raw, tr.corrected, np.asarray(motion.final_weights),
                       None if r is None else np.asarray(r.indices),
                       None if r is None else {"d_b": np.asarray(r.d_b), "d_m": np.asarray(r.d_m),
                                               "d_f": np.asarray(r.d_f)})


def motion_view(motion: MotionResult, alignment: SpeechAlignment | None) -> MotionView:
    """What the views show of ``motion``; ``alignment`` (the dub's, on its own clock) stands in for the
    motion's own when that has none (the renderer's motion is computed without speech)."""
    al = motion.alignment or alignment
    off = float(motion.dub_start_s)   # the alignment is on the dub's own clock
    words, phones = ([], []) if al is None else (shift_segments(al.words, off), shift_segments(al.phones, off))
    return MotionView(curve_tables(motion), words, phones, motion.synthesised_geometry(),
                      mouth_mask(motion.target_model))


class EditingSession(Protocol):
    """An open project with what has been computed for it, as the editor uses it.

    Attributes
    ----------
    project : Project
    document : Document
        What the edit commands change.
    timebase : Timebase
        The target's timeline (the master clock).
    target_info, dubber_info : MediaInfo
        The clips' probes (no ``dubber_info`` without a dubber clip).
    target_track, dubber_track : FaceTrack or None
        The captures, once analysed.
    summary : dict
        The last analysis's summary (``{}`` before one): placement, suggestion,
        speech source and warnings, figures (:func:`~vdub_studio.pipeline.graph.analysis_summary`).
    """

    project: Project
    document: Document
    timebase: Timebase
    target_info: MediaInfo
    dubber_info: MediaInfo | None
    target_track: FaceTrack | None
    dubber_track: FaceTrack | None
    summary: dict

    @property
    def analysed(self) -> bool:
        """Whether the faces are captured (the session can render)."""

    @property
    def alignment(self) -> SpeechAlignment | None:
        """The dub's words and phones on its own clock (None before the analysis)."""

    # media
    def clip_frame(self, role: str, k: int) -> np.ndarray:
        """Frame ``k`` of the "target" or "dubber" clip itself."""

    def source_frame(self, role: str, t: int, *, doc: ProjectSnapshot | None = None) -> np.ndarray:
        """The target's frame ``t``, or the dubber's frame shown at target frame ``t`` in ``doc`` (None: now)."""

    def dubber_index(self, t: int, *, doc: ProjectSnapshot | None = None) -> int:
        """The dubber frame shown at target frame ``t`` where ``doc`` (None: now) places the dubber."""

    def dub_start(self) -> float:
        """Where the dub's sample 0 sits on the target timeline, in seconds."""

    def dub_audio(self, rate: int | None = None) -> tuple[np.ndarray, int]:
        """The dub as mono float32 samples and their rate."""

    # edits
    def apply(self, command: Command) -> FrameRange:
        """Do ``command`` and bring the motion up to date; the frames whose result may differ."""

    def revert(self, command: Command) -> FrameRange:
        """Undo ``command`` and bring the motion up to date."""

    def edit(self, command: Command, *, undo: bool = False) -> tuple[MethodParams, Change]:
        """Change the project only (fast, on the GUI thread); what :meth:`refresh` needs."""

    def refresh(self, params_before: MethodParams, change: Change) -> FrameRange:
        """Bring the result up to date after :meth:`edit` (slow: off the GUI thread); the frames that may differ."""

    def invalidate(self, frames: FrameRange | None = None) -> None:
        """Forget the previews in ``frames`` (all when None)."""

    def invalidate_interior(self) -> None:
        """Forget the teeth model and every preview (another teeth frame was chosen)."""

    # results
    def composite_frame(self, t: int, *, cancel: threading.Event | None = None,
                        doc: ProjectSnapshot | None = None) -> np.ndarray:
        """The result frame ``t`` of the document ``doc`` (a snapshot; None: now) as the export writes it."""

    def motion_view(self) -> MotionView | None:
        """What the views show of the current motion (None before the analysis; slow: off the GUI thread)."""

    # jobs
    def analyse(self, progress: Progress | None = None, *, apply_events: bool = True,
                until: str = "retrieval", doc: ProjectSnapshot | None = None) -> tuple[LipEvent, ...]:
        """Run the analysis here (of the snapshot ``doc``, when given); the detected events."""

    def motion_key(self) -> str:
        """A key of what the motion is computed from now (taken before an analysis elsewhere)."""

    def adopt_analysis(self, handoff: AnalysisHandoff, key_before: str,
                       progress: Progress | None = None) -> tuple[LipEvent, ...]:
        """Take over an analysis run in another process; the detected events."""

    def export_formats(self) -> tuple[str, ...]:
        """What :meth:`export` can write now."""

    def export(self, output: str | Path, fmt: str = "mp4", progress: Progress | None = None,
               frame_range: tuple[int, int | None] | None = None, overwrite: bool = True,
               crf: int | None = None, burn_in: bool = False, provenance: bool = True,
               doc: ProjectSnapshot | None = None) -> int:
        """Write the shot (or its curves) of the document ``doc``; the number of frames written."""

    def metrics(self, progress: Progress | None = None, *, doc: ProjectSnapshot | None = None) -> dict:
        """The quality figures of the composite of the document ``doc``."""

    # lifecycle
    def save(self) -> None:
        """Save the project."""

    def close(self) -> None:
        """Release the open media."""


def detections_to_apply(project: Project, detected: tuple[LipEvent, ...] | list[LipEvent] | None
                        ) -> list[LipEvent] | None:
    """The events after an analysis's detections are merged with the project's events of now.

    The editor's edited and verified events are kept, detections over a span
    the editor deleted are not added again
    (:func:`~vdub_studio.pipeline.motion.merge_with_edits`). None when nothing
    would change (or nothing was detected): no edit to apply.
    """
    if detected is None:
        return None
    current = list(project.events)
    merged = merge_with_edits(current, list(detected), suppressed_spans(project))
    return None if set(merged) == set(current) else merged
