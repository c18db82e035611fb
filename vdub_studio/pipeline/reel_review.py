"""Working through a reel's shots in the editor: filters, the next shot to review, status changes, thumbnails, marks.

The editor's Shots dock (docs/reels.md, "The Shots dock") is a view of these
Qt-free functions:

- :func:`shot_matches` / :func:`filter_shots`: the dock's filter;
- :func:`next_to_review`: which shot "Approve and next" opens;
- :func:`review_status`: what approving, or sending a shot back to review, makes of its status;
- :func:`thumbnail_frame`, :func:`thumbnail_path`, :func:`make_thumbnail`: a
  frame from the middle of each shot, cached in the reel's disposable
  ``cache/thumbnails/`` folder under a name made from what it shows;
- :func:`reel_of` and :func:`shot_marks`: whether an open project is a reel's
  shot, and where the shot starts and ends on the reel (and any cut inside its
  clip), for the timeline.

A shot *awaits review* when it is analysed, flagged or not (``analysed`` or
``needs review``): an editor has to look at every dubbed shot before it is
approved. Pending shots are not analysed yet, skipped ones are not dubbed.
"""

from __future__ import annotations

import hashlib
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from vdub_studio.core.errors import VdubError
from vdub_studio.core.reel import REEL_FILE, Reel, Shot, ShotStatus

#: The dock's filters, in the order it offers them.
FILTERS = ("all", "needs review", "approved", "pending", "skipped")
#: Statuses of a shot an editor still has to look at (the "needs review" filter, "Approve and next").
TO_REVIEW = (ShotStatus.ANALYSED, ShotStatus.NEEDS_REVIEW)
#: Review actions and the statuses each may start from.
ACTIONS = {"approve": TO_REVIEW, "needs review": (ShotStatus.ANALYSED, ShotStatus.APPROVED, ShotStatus.NEEDS_REVIEW)}
#: Default thumbnail width in pixels (the dock shows it at this size).
THUMB_WIDTH = 64
#: Bump when a thumbnail made from the same frame would look different.
THUMB_VERSION = 1
THUMB_DIR = ("cache", "thumbnails")


def shot_matches(shot: Shot, which: str) -> bool:
    """Whether ``shot`` passes the dock's filter ``which`` (one of :data:`FILTERS`).

    ``"needs review"`` passes every shot that awaits review (:data:`TO_REVIEW`).

    Examples
    --------
    >>> s = Shot("shot_01", 0, 10, status=ShotStatus.ANALYSED)
    >>> shot_matches(s, "needs review"), shot_matches(s, "approved"), shot_matches(s, "all")
    (True, False, True)
    """
    if which not in FILTERS:
        raise ValueError(f"filter must be one of {', '.join(FILTERS)}, got {which!r}")
    if which == "all":
        return True
    if which == "needs review":
        return shot.status in TO_REVIEW
    return shot.status.value == which


def filter_shots(shots: Iterable[Shot], which: str) -> list[Shot]:
    """The shots that pass the filter ``which``, in reel order."""
    return [s for s in shots if shot_matches(s, which)]


def filter_counts(shots: Sequence[Shot]) -> dict[str, int]:
    """How many shots each filter of :data:`FILTERS` passes."""
    return {f: len(filter_shots(shots, f)) for f in FILTERS}


def next_to_review(shots: Sequence[Shot], current: str | None = None) -> str | None:
    """The name of the next shot that awaits review after ``current``, wrapping to the start.

    Parameters
    ----------
    shots : sequence of Shot
        In reel order.
    current : str, optional
        The shot open now (never the answer); None starts from the first shot.

    Returns
    -------
    str or None
        None when no other shot awaits review.

    Examples
    --------
    >>> S = ShotStatus
    >>> shots = [Shot("a", 0, 5, status=S.NEEDS_REVIEW), Shot("b", 5, 9, status=S.APPROVED),
    ...          Shot("c", 9, 12, status=S.ANALYSED)]
    >>> next_to_review(shots, "a"), next_to_review(shots, "c"), next_to_review(shots)
    ('c', 'a', 'a')
    """
    names = [s.name for s in shots]
    start = names.index(current) + 1 if current in names else 0
    for s in list(shots[start:]) + list(shots[:start]):
        if s.name != current and s.status in TO_REVIEW:
            return s.name
    return None


def neighbour(shots: Sequence[Shot], current: str | None, step: int) -> str | None:
    """The shot ``step`` places from ``current`` in reel order, skipped shots passed over (None past either end)."""
    names = [s.name for s in shots if s.status is not ShotStatus.SKIPPED]
    if not names:
        return None
    if current not in names:
        return names[0] if step > 0 else names[-1]
    i = names.index(current) + step
    return names[i] if 0 <= i < len(names) else None


def review_status(shot: Shot, action: str) -> ShotStatus:
    """The status ``shot`` gets from the review ``action`` (``"approve"`` or ``"needs review"``).

    Raises
    ------
    VdubError
        One sentence when the shot's status does not allow it: a pending shot
        is analysed first, a skipped one is not dubbed.

    Examples
    --------
    >>> review_status(Shot("s", 0, 5, status=ShotStatus.ANALYSED), "approve").value
    'approved'
    >>> review_status(Shot("s", 0, 5, status=ShotStatus.APPROVED), "needs review").value
    'needs review'
    """
    if action not in ACTIONS:
        raise ValueError(f"action must be one of {', '.join(ACTIONS)}, got {action!r}")
    if shot.status not in ACTIONS[action]:
        why = {ShotStatus.PENDING: "it is not analysed yet: analyse it first",
               ShotStatus.SKIPPED: f"it is skipped ({shot.skip_reason or 'not dubbed'})",
               ShotStatus.APPROVED: "it is approved already"}[shot.status]
        raise VdubError(f"shot {shot.name} cannot be {'approved' if action == 'approve' else 'sent back to review'}: "
                        f"{why}")
    return ShotStatus.APPROVED if action == "approve" else ShotStatus.NEEDS_REVIEW


def status_text(shot: Shot, *, full: bool = False, width: int = 48) -> str:
    """The status as the dock writes it: with the skip reason or the error (cut to ``width`` unless ``full``).

    Examples
    --------
    >>> status_text(Shot("s", 0, 5, status=ShotStatus.SKIPPED, skip_reason="no face in the shot"))
    'skipped: no face in the shot'
    >>> status_text(Shot("s", 0, 5, status=ShotStatus.NEEDS_REVIEW, error="x" * 60), width=20)
    'needs review: xxxxx…'
    """
    why = shot.skip_reason if shot.status is ShotStatus.SKIPPED else shot.error
    text = f"{shot.status.value}: {why}" if why else shot.status.value
    return text if full or len(text) <= width else text[:width - 1] + "\u2026"


def face_text(shot: Shot) -> str:
    """Which face is dubbed, and who chose it (the dock's Face column).

    Examples
    --------
    >>> face_text(Shot("s", 0, 5, face=[12, 244.2, 185.2], face_score=0.36))
    'at 244,185 (auto, 0.36)'
    >>> face_text(Shot("s", 0, 5, face=1, face_auto=False))
    'no. 1 from the left (editor)'
    """
    face = shot.face
    if face is None:
        what = "largest"
    elif isinstance(face, int):
        what = f"no. {face} from the left"
    else:
        what = f"at {face[-2]:.0f},{face[-1]:.0f}"
    if not shot.face_auto:
        return f"{what} (editor)"
    return f"{what} (auto, {shot.face_score:.2f})" if shot.face_score is not None else what


# ----------------------------------------------------------------- thumbnails


def thumbnail_frame(shot: Shot) -> int:
    """The frame of the shot's own clip its thumbnail shows: the middle one.

    Examples
    --------
    >>> thumbnail_frame(Shot("s", 75, 175)), thumbnail_frame(Shot("s", 0, 1))
    (50, 0)
    """
    return shot.frames // 2


def thumbnail_path(reel: Reel, shot: Shot, *, width: int = THUMB_WIDTH) -> Path:
    """Where the thumbnail of ``shot`` is cached: ``cache/thumbnails/NAME.KEY.png`` in the reel folder.

    The key is a hash of what the picture shows there (the picture's content
    hash, the shot's frames, the frame shown, the width), so a thumbnail is
    made again only when one of them changes.
    """
    doc = f"{reel.picture.sha256}|{shot.start}|{shot.stop}|{thumbnail_frame(shot)}|{int(width)}|{THUMB_VERSION}"
    key = hashlib.sha256(doc.encode()).hexdigest()[:16]
    return reel.folder.joinpath(*THUMB_DIR, f"{shot.name}.{key}.png")


def make_thumbnail(reel: Reel, shot: Shot, *, width: int = THUMB_WIDTH) -> Path:
    """The cached thumbnail of ``shot``, made from its clip when missing; returns its path.

    The frame is decoded from the shot's clip (``media/NAME.mkv``, a lossless
    copy of the picture's frames), scaled to ``width`` pixels and written as a
    PNG under a temporary name, then renamed. Older thumbnails of the same shot
    (other keys) are removed; nothing else in the folder is touched.

    Raises
    ------
    VdubError
        The clip cannot be read.
    """
    import cv2

    from vdub_studio.core.atomic import atomic_path
    from vdub_studio.media import iter_frames

    out = thumbnail_path(reel, shot, width=width)
    if out.is_file():
        return out
    k = thumbnail_frame(shot)
    rgb = next((f for _, f in iter_frames(reel.shot_clip(shot), start=k, stop=k + 1)), None)
    if rgb is None:
        raise VdubError(f"shot {shot.name}: its clip has no frame {k}")
    h, w = rgb.shape[:2]
    height = max(1, int(round(h * width / float(w))))
    small = cv2.resize(rgb, (int(width), height), interpolation=cv2.INTER_AREA)
    ok, png = cv2.imencode(".png", cv2.cvtColor(small, cv2.COLOR_RGB2BGR))
    if not ok:
        raise VdubError(f"shot {shot.name}: its thumbnail could not be encoded")
    with atomic_path(out) as tmp:
        tmp.write_bytes(png.tobytes())
    own = re.compile(re.escape(shot.name) + r"\.[0-9a-f]{16}\.png")   # the names this function gives
    for old in out.parent.glob(f"{shot.name}.*.png"):
        if old != out and own.fullmatch(old.name):
            old.unlink(missing_ok=True)
    return out


# ----------------------------------------------------------------- the timeline


def reel_of(project_folder: str | Path) -> Path | None:
    """The reel folder a shot project belongs to (``REEL/shots/NAME.vdub``), or None."""
    folder = Path(project_folder)
    parent = folder.parent
    if parent.name == "shots" and (parent.parent / REEL_FILE).is_file():
        return parent.parent
    return None


@dataclass(frozen=True)
class ShotMark:
    """A line on the timeline of a shot project.

    Attributes
    ----------
    seconds : float
        On the shot's own timeline (0 = its first frame).
    kind : {"in", "out", "cut"}
    label : str
        What the timeline writes beside it.
    """

    seconds: float
    kind: str
    label: str


def shot_marks(shot: Shot, reel: Reel, *, cuts: Sequence[int] = ()) -> list[ShotMark]:
    """Where ``shot`` starts and ends on the reel, and where its clip cuts, on the shot's own timeline.

    Parameters
    ----------
    shot : Shot
    reel : Reel
        For the record timecodes (the picture's start timecode plus the frame).
    cuts : sequence of int
        First frames of the parts after each cut inside the shot's clip
        (:func:`~vdub_studio.pipeline.cuts.project_cuts`); a cut means the shot
        list missed one.

    Returns
    -------
    list of ShotMark
        In, the cuts, out, in time order.

    Examples
    --------
    >>> from fractions import Fraction
    >>> from vdub_studio.core.project import MediaRef
    >>> ref = MediaRef("p.mp4", 1, "0" * 64)
    >>> reel = Reel(Path("r.vdubreel"), ref, ref, Fraction(25), 200, start_timecode="01:00:00:00")
    >>> [(m.seconds, m.kind, m.label) for m in shot_marks(Shot("shot_02", 75, 175), reel, cuts=[40])]
    [(0.0, 'in', 'shot_02 in 01:00:03:00'), (1.6, 'cut', 'cut at 01:00:04:15'), (4.0, 'out', 'out 01:00:07:00')]
    """
    fps = float(reel.fps)
    marks = [ShotMark(0.0, "in", f"{shot.name} in {reel.timecode_of(shot.start)}")]
    for k in sorted(int(c) for c in cuts):
        if 0 < k < shot.frames:
            marks.append(ShotMark(k / fps, "cut", f"cut at {reel.timecode_of(shot.start + k)}"))
    marks.append(ShotMark(shot.frames / fps, "out", f"out {reel.timecode_of(shot.stop)}"))
    return marks
