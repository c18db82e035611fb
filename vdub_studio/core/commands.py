"""Qt-free edit commands: every change an editor makes to a project.

A command stores identifiers and values, never references to live objects, so
it can be re-done after other edits. ``do`` and ``undo`` act on a
:class:`Document` (the project plus the target timebase) and return a
:class:`Change`: the :class:`FrameRange` of target frames whose output
changed, so the pipeline re-renders only those, and the :class:`Aspect` of the
document it changed, so each view refreshes only for what it shows. The GUI
wraps commands in a ``QUndoStack`` adapter; the command line and tests use
:class:`CommandStack`.

This module gathers them; they live in three modules:

- :mod:`vdub_studio.core.command_base`: :class:`FrameRange`, :class:`Aspect`,
  :class:`Change`, :class:`Document`, the :class:`Command` protocol and :class:`CommandStack`;
- :mod:`vdub_studio.core.event_commands`: the commands on the lip events;
- :mod:`vdub_studio.core.choice_commands`: parameters, gains, curve keys, consent,
  the face and the teeth choices.

Where edits live in the project
-------------------------------
Each is a typed field of the document (``core/document.py``,
:class:`~vdub_studio.core.document.ProjectSnapshot`), replaced by the command:

- events: ``project.events`` (a tuple kept sorted by start time);
- parameters: ``project.params`` (a frozen :class:`~vdub_studio.core.params.MethodParams`);
- per-curve gains: ``project.gains`` (``project.gain_map()`` as a dict);
- key-framed overrides: ``project.curve_overrides``, :class:`~vdub_studio.core.curves.CurveOverride`
  values sorted by curve;
- spans of deleted detected events: ``project.suppressed``, ``(start, end)`` in seconds
  (re-detection skips them);
- the face followed in each clip: ``project.target_face`` / ``project.dubber_face``
  (an index from the left, an ``(x, y)`` pixel, a ``(frame, x, y)`` pick, or None: the capture's default);
- the teeth proxies' source frame: ``project.teeth_frame`` (None: automatic);
- the consent records: ``project.consent``.
"""

from __future__ import annotations

from vdub_studio.core.choice_commands import (SetConsentCommand, SetCurveKeyCommand, SetFaceChoiceCommand,
                                              SetGainCommand, SetParamCommand, SetTeethFrameCommand, curve_keys)
from vdub_studio.core.command_base import (RAMP_WINDOWS, Aspect, Change, Command, CommandStack, Document, FrameRange,
                                           same_gesture)
from vdub_studio.core.document import FACE_ROLES
from vdub_studio.core.event_commands import (DETECTED_SOURCES, AddEventCommand, DeleteEventCommand,
                                             MergeEventsCommand, MoveBoundaryCommand, ReplaceEventsCommand,
                                             SetEventKindCommand, SetEventStatusCommand, SplitEventCommand,
                                             suppressed_spans)

__all__ = [
    "DETECTED_SOURCES", "FACE_ROLES", "RAMP_WINDOWS", "AddEventCommand", "Aspect", "Change", "Command",
    "CommandStack", "DeleteEventCommand", "Document", "FrameRange", "MergeEventsCommand", "MoveBoundaryCommand",
    "ReplaceEventsCommand", "SetConsentCommand", "SetCurveKeyCommand", "SetEventKindCommand",
    "SetEventStatusCommand", "SetFaceChoiceCommand", "SetGainCommand", "SetParamCommand", "SetTeethFrameCommand",
    "SplitEventCommand", "curve_keys", "same_gesture", "suppressed_spans",
]
