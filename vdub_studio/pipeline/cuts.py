"""Hard cuts in a project's clips (docs/architecture.md, "Cuts").

The face track, the face models, the appearance and the retrieval's temporal
term all assume that the picture does not jump: :func:`check_cuts` finds the
cuts of both clips before any work (``dub --cuts split`` needs them to split
the target, :mod:`vdub_studio.pipeline.shots`); otherwise the face capture finds
them in its own pass over each clip (``pipeline/stages.py``) and ``dub``
refuses a clip with a cut right after its capture (:func:`refuse_cuts`).
:func:`project_cuts` gives where a project's clip cuts (cached by content).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vdub_studio.core.errors import MediaError
from vdub_studio.core.progress import Progress
from vdub_studio.core.project import Project
from vdub_studio.media.cuts import Cut, detect_cuts
from vdub_studio.pipeline.cache import StageCache, stage_key

CUTS_VERSION = 1
CUT_POLICIES = ("refuse", "split")


def _where(cuts) -> str:
    first = ", ".join(f"frame {c.frame} ({c.seconds:.2f} s)" for c in cuts[:3])
    return first + (f" and {len(cuts) - 3} more" if len(cuts) > 3 else "")


def check_cuts(target: Path, dubber: Path | None, *, policy: str = "refuse",
               progress: Progress | None = None) -> list[Cut]:
    """The target's cuts; raise :class:`MediaError` for a cut the policy does not allow.

    A cut in the dubber's take is always refused (its motion would jump); a cut
    in the target is refused unless ``policy`` is ``"split"``.
    """
    if policy not in CUT_POLICIES:
        raise ValueError(f"policy must be one of {CUT_POLICIES}, got {policy!r}")
    if dubber is not None:   # None: an audio-driven dub
        refuse_cuts("dubber", dubber, detect_cuts(dubber))
    cuts = detect_cuts(target, progress=progress)
    if policy == "refuse":
        refuse_cuts("target", target, cuts)
    return cuts


def refuse_cuts(role: str, path: Path, cuts) -> None:
    """Raise the :class:`MediaError` that refuses a ``role`` clip with ``cuts`` (:class:`Cut` or first frames
    of a project's :func:`project_cuts` timeline, at ``fps`` of the clip); nothing when there are none."""
    if not cuts:
        return
    if not isinstance(cuts[0], Cut):
        from vdub_studio.media import probe

        fps = float(probe(path).fps)
        cuts = [Cut(int(f), int(f) / fps) for f in cuts]
    if role == "dubber":
        raise MediaError(f"the dubber take {Path(path).name} has a hard cut at {_where(cuts)}: "
                         "give one continuous take")
    raise MediaError(f"the target {Path(path).name} has a hard cut at {_where(cuts)}: dub each shot on its own, "
                     "or pass --cuts split to dub the parts as separate shots")


def _cuts_key(project: Project, role: str) -> str:
    ref = project.target if role == "target" else project.dubber
    return stage_key("detect_cuts", CUTS_VERSION, inputs=[ref.sha256])


def record_cuts(project: Project, role: str, cuts: list[Cut]) -> None:
    """Keep the cuts :func:`check_cuts` found in the project's ``role`` clip, so that
    :func:`project_cuts` does not decode the clip again for them."""
    StageCache(project.cache_dir).put(_cuts_key(project, role),
                                      {"frames": np.asarray([c.frame for c in cuts], dtype=np.int64)})


def project_cuts(project: Project, role: str, *, store: bool = True) -> list[int]:
    """First frames of the shots after each cut in the project's ``role`` clip (cached by content).

    ``store=False`` reads the cache but never writes it (``info`` only reads).
    """
    cache = StageCache(project.cache_dir)
    key = _cuts_key(project, role)
    hit = cache.get(key)
    if hit is not None:
        return [int(f) for f in hit["frames"]]
    path = project.target_path() if role == "target" else project.dubber_path()
    frames = [c.frame for c in detect_cuts(path)]
    if store:
        cache.put(key, {"frames": np.asarray(frames, dtype=np.int64)})
    return frames
