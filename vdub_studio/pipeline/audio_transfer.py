"""The audio-driven curves through the editor's controls, where the transferred dubber curves go.

Kept apart from :mod:`vdub_studio.pipeline.audio_motion` so that the motion
update after an edit (:func:`~vdub_studio.pipeline.motion.update_motion`) can
re-run it without the two modules importing each other.
"""

from __future__ import annotations

import numpy as np

from vdub_studio.core.performance import MOUTH_NAMES, FaceTrack
from vdub_studio.core.project import ProjectSnapshot
from vdub_studio.synthesis.transfer import (TransferResult, limit_to_actor_range, rest_weights,
                                            transfer_weights)


def audio_transfer(doc: ProjectSnapshot, target_track: FaceTrack, driving: np.ndarray,
                   still: np.ndarray | None = None) -> TransferResult:
    """The audio-driven curves through the editor's controls (as the transferred dubber curves are).

    The driving weights are the actor's own, so the rest-pose correction is the
    identity (the actor's rest is both rests); expressiveness, gains, overrides
    and the range limit act as in the video-driven path. In the ``still``
    frames (the stem's silences) the curves the transfer takes from the actor
    (cheeks, nose, eyes) are held at the driving rest pose too: the personalised
    model lets them move the lips a little, and a silence does not move.
    """
    p = doc.params
    actor = np.asarray(target_track.blendshapes, dtype=np.float64)
    names = target_track.blendshape_names
    valid = np.asarray(target_track.valid)
    mapped = np.asarray(driving, dtype=np.float64)
    if p.extrapolation > 0:
        cols = [names.index(n) for n in MOUTH_NAMES if n in names]
        mapped = limit_to_actor_range(mapped, actor, columns=cols, factor=p.extrapolation, actor_valid=valid)
    overrides = list(doc.curve_overrides)
    rest = rest_weights(np.where(np.isfinite(actor), actor, 0.0), names=names, valid=valid)
    if still is not None and np.any(still):
        actor = actor.copy()
        rows = np.asarray(still, bool) & np.isfinite(actor).all(axis=1)
        actor[rows] = mapped[rows]
    return transfer_weights(actor, mapped, names=names, expressiveness=p.expressiveness,
                            gains=doc.gain_map() or None, overrides=overrides,
                            actor_valid=valid, dubber_rest=rest)
