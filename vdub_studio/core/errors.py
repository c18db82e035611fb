"""Errors that carry a message meant for the user.

Every stage raises :class:`VdubError` (or a subclass) with one clear sentence
when its input is unusable. The command line prints that sentence alone and
exits non-zero; the GUI shows it in a dialog. Any other exception is a bug.
"""

from __future__ import annotations


class VdubError(Exception):
    """A problem with the user's input or environment, stated in one line."""


class MediaError(VdubError):
    """A media file is missing, unreadable, or lacks a needed stream."""


class NoFaceError(VdubError):
    """No usable face was found in a shot."""


class ModelError(VdubError):
    """A model file could not be found, fetched or verified."""


class ProjectError(VdubError):
    """A project folder is missing, damaged, or refers to changed media."""


class SpeechError(VdubError):
    """The speech analysis cannot run on the given audio or script."""


class Cancelled(Exception):
    """Raised inside a stage when the user cancelled the work.

    Not a :class:`VdubError`: cancelling is not a failure and shows no error.
    """
