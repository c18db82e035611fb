"""Delivering a reel: the whole picture with the dubbed shots replaced, the stem muxed, the timecode kept.

``docs/reels.md`` ("Delivery") describes what the online editor receives. This
module works on a plain list of :class:`ShotCut` (a shot's record range in the
picture, its rendered media or None when it stays as it is, and what the QC
report shows of it), so it does not depend on how a reel project stores its
shots. :func:`render_reel` checks everything before any work, then streams the
reel through :func:`~vdub_studio.media.conform.assemble`: packets of untouched
shots are copied when the picture is already in the delivery codec, so those
frames decode bit for bit as the picture's; every run it has to re-encode is
listed, with the reason, in :attr:`DeliveryResult.notes`.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path

from vdub_studio.core.errors import MediaError, VdubError
from vdub_studio.core.progress import Progress, null_progress
from vdub_studio.core.safety import Output, check_outputs
from vdub_studio.media.conform import CODECS, AssembleResult, Run, assemble, audio_codec, codec_spec

#: Shot statuses (those of a reel's shot list).
STATUSES = ("pending", "analysed", "needs review", "approved", "skipped")


@dataclass(frozen=True)
class ShotCut:
    """One shot of a reel as delivery sees it.

    Parameters
    ----------
    name : str
        The shot's name (``"shot_003"``).
    start, stop : int
        Record frames ``[start, stop)`` of the shot in the picture.
    media : Path, optional
        The shot's rendered frames, a video file or a PNG sequence folder (its
        frame 0 is picture frame ``start``); None when the shot is delivered as
        the picture has it.
    status : str
        One of :data:`STATUSES` (a reel's ``ShotStatus`` is taken as its value).
    figures : mapping of str to float
        Quality figures of the dub (``closure_hit_rate``, ``open_corr``,
        ``flicker_ratio``, ... as :func:`~vdub_studio.pipeline.metrics.composite_quality`
        names them), shown by the report.
    flags : tuple of str
        Problems a reviewer must look at (see :func:`~vdub_studio.pipeline.reel_report.shot_flags`).
    notes : str
        The editor's notes.
    skip_reason : str
        Why the shot is not dubbed ("" otherwise).
    error : str
        The last analysis or render error of the shot ("" when none).
    project : Path, optional
        The shot's project folder (the report draws its closures from it).

    The names follow a reel's shot list (``reel.json``), so a reel's shot maps
    field for field.
    """

    name: str
    start: int
    stop: int
    media: Path | None = None
    status: str = "pending"
    figures: Mapping[str, float] = field(default_factory=dict)
    flags: tuple[str, ...] = ()
    notes: str = ""
    skip_reason: str = ""
    error: str = ""
    project: Path | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "status", str(getattr(self.status, "value", self.status)))
        if self.media is not None:
            object.__setattr__(self, "media", Path(self.media))
        if self.project is not None:
            object.__setattr__(self, "project", Path(self.project))

    @property
    def frames(self) -> int:
        """Length in frames."""
        return self.stop - self.start

    @property
    def dubbed(self) -> bool:
        """Whether the delivery replaces the shot's frames."""
        return self.media is not None


@dataclass(frozen=True)
class DeliveryResult:
    """What :func:`render_reel` wrote, and what it had to re-encode."""

    output: Path
    codec: str
    frames: int
    copied_frames: int
    encoded_frames: int
    audio: str
    timecode: str | None
    notes: tuple[str, ...]
    untouched_copied: bool = True   #: every untouched frame was copied: it decodes bit for bit as the picture's


def check_shots(shots: Sequence[ShotCut], n_frames: int) -> list[ShotCut]:
    """The shots sorted by start; raise :class:`VdubError` if one leaves the picture or two overlap.

    Examples
    --------
    >>> [s.name for s in check_shots([ShotCut("b", 5, 9), ShotCut("a", 0, 5)], 9)]
    ['a', 'b']
    """
    ordered = sorted(shots, key=lambda s: s.start)
    names = set()
    for s in ordered:
        if s.name in names:
            raise VdubError(f"two shots are called {s.name}; give each its own name")
        names.add(s.name)
        if not 0 <= s.start < s.stop <= n_frames:
            raise VdubError(f"shot {s.name} (frames {s.start}-{s.stop - 1}) is not inside the picture "
                            f"(frames 0-{n_frames - 1})")
        if s.status not in STATUSES:
            raise VdubError(f"shot {s.name} has the status {s.status!r}; use one of {', '.join(STATUSES)}")
    for a, b in zip(ordered, ordered[1:]):
        if b.start < a.stop:
            raise VdubError(f"shots {a.name} and {b.name} overlap (frames {b.start}-{a.stop - 1})")
    return ordered


def delivery_runs(picture: Path, shots: Sequence[ShotCut], n_frames: int) -> list[Run]:
    """The runs of the delivered reel: the picture between the dubbed shots, each dubbed shot's media in its place.

    Examples
    --------
    >>> from pathlib import Path
    >>> [(r.start, r.stop, r.label) for r in delivery_runs(Path("p.mov"), [ShotCut("s2", 4, 8, Path("s2.mov"))], 10)]
    [(0, 4, 'picture'), (4, 8, 's2'), (8, 10, 'picture')]
    """
    runs: list[Run] = []
    at = 0
    for s in sorted((s for s in shots if s.dubbed), key=lambda s: s.start):
        if s.start > at:
            runs.append(Run(at, s.start, Path(picture), at, "picture"))
        runs.append(Run(s.start, s.stop, Path(s.media), 0, s.name))
        at = s.stop
    if at < n_frames:
        runs.append(Run(at, n_frames, Path(picture), at, "picture"))
    return runs


def picture_start_frame(path: str | os.PathLike, fps: Fraction) -> int:
    """The frame count of a file's start timecode (0 when it carries none, or is a PNG sequence folder)."""
    from vdub_studio.core.timecode import timecode_to_frame
    from vdub_studio.media.timecode import source_timecode

    if Path(path).is_dir():
        return 0
    tc = source_timecode(path)
    if tc is None:
        return 0
    try:
        return timecode_to_frame(tc, fps)
    except ValueError:
        return 0


def _check_media(shot: ShotCut, fps: Fraction, size: tuple[int, int]) -> None:
    from vdub_studio.media import probe
    from vdub_studio.media.conform import read_sequence_frame, sequence_frames

    what = f"the render of shot {shot.name} ({shot.media.name})"
    if shot.media.is_dir():   # a PNG sequence: no rate of its own, it is taken at the picture's
        n = sequence_frames(shot.media)
        if n == 0:
            raise MediaError(f"{what} is a folder without a PNG sequence (frame_000000.png ...)")
        h, w = read_sequence_frame(shot.media, 0).shape[:2]
        shown = (w, h)
    else:
        info = probe(shot.media)
        n, shown = info.timeline_frames, info.display_size
        if Fraction(info.fps) != fps:
            raise MediaError(f"{what} runs at {float(info.fps):g} fps, the picture at {float(fps):g}")
    if shown != size:
        raise MediaError(f"{what} is {shown[0]}x{shown[1]}, the picture {size[0]}x{size[1]}")
    if n < shot.frames:
        raise MediaError(f"{what} holds {n} frames, the shot {shot.frames}")


def render_reel(picture: str | os.PathLike, shots: Sequence[ShotCut], stem: str | os.PathLike | None,
                out: str | os.PathLike, *, codec: str = "prores_hq", overwrite: bool = False,
                provenance: bool = True, progress: Progress | None = None) -> DeliveryResult:
    """Write the whole reel: the picture with every dubbed shot's frames replaced, the stem, the timecode.

    Parameters
    ----------
    picture : path-like
        The reel's picture.
    shots : sequence of ShotCut
        The shots; those with ``media`` are replaced by it, frame for frame.
    stem : path-like, optional
        The dub stem, muxed as it is: on the picture's timeline from its first
        frame, or placed by timecode when both carry one
        (:func:`~vdub_studio.pipeline.timing.stem_start`); never trimmed. PCM in a
        MOV delivery is copied sample for sample.
    out : path-like
        ``.mov`` for ProRes and DNxHR, ``.mp4`` for H.264.
    codec : {"mp4", "prores_hq", "dnxhr_hqx"}
    overwrite : bool
        Whether an existing ``out`` may be replaced.
    provenance : bool
        Sign the file with content credentials (``docs/provenance.md``): the
        re-synthesised frames of every dubbed shot that has a shot project, on
        the reel's frame numbers, described from the first such project (as
        ``dub --cuts split`` does). A dubbed shot without a project is named in
        the notes as not covered; if none has one the file is not signed, and the
        notes say so.
    progress : Progress, optional
        Updated once per frame; cancelling leaves no output.

    Returns
    -------
    DeliveryResult
        ``notes`` says which runs were re-encoded and why, how the stem was
        muxed, and what the content credentials cover.

    Raises
    ------
    VdubError
        For an unknown codec, an output that is an input (or exists, without
        ``overwrite``), shots that overlap or leave the picture, or a render that
        does not fit its shot; nothing is written then.
    """
    from vdub_studio.media import probe
    from vdub_studio.media.timecode import source_timecode
    from vdub_studio.pipeline.timing import stem_start

    progress = progress or null_progress()
    spec = codec_spec(codec)
    picture, out = Path(picture), Path(out)
    inputs = [("picture", picture), ("dub stem", None if stem is None else Path(stem))]
    inputs += [(f"render of shot {s.name}", s.media) for s in shots if s.media is not None]
    check_outputs([Output(out, "-o", suffixes=spec.suffixes)], inputs=inputs,
                  projects=[s.project for s in shots if s.project is not None], overwrite=overwrite)
    info = probe(picture)
    info.check_complete()
    fps, size = Fraction(info.fps), info.display_size
    ordered = check_shots(shots, info.timeline_frames)
    for s in ordered:
        if s.dubbed:
            _check_media(s, fps, size)
    projects = {}
    if provenance:   # read before any work: a damaged shot project must not leave an unsigned reel behind
        from vdub_studio.core.project import Project

        projects = {s.name: Project.load(s.project) for s in ordered if s.dubbed and s.project is not None}
    offset = 0.0
    if stem is not None:
        audio_codec(stem)   # a stem without audio is refused before any work
        offset, _ = stem_start(picture, Path(stem))
    tc = source_timecode(picture)
    res = assemble(delivery_runs(picture, ordered, info.timeline_frames), out, codec=spec.name, fps=fps, size=size,
                   audio=stem, audio_offset_s=offset, timecode=tc, reference=picture, overwrite=overwrite,
                   progress=progress)
    notes = list(delivery_notes(res, spec.name, picture))
    if provenance:
        notes += _sign(out, spec.muxer, ordered, projects, res.frames)
    untouched = all(r.mode == "copy" for r in res.runs if r.run.source == picture)
    return DeliveryResult(out, spec.name, res.frames, res.copied_frames, res.encoded_frames, res.audio, tc,
                          tuple(notes), untouched)


def _sign(out: Path, muxer: str, shots: Sequence[ShotCut], projects: dict, frames: int) -> list[str]:
    """Sign the delivered reel (see :func:`render_reel`); the notes about what the credentials cover."""
    from vdub_studio.pipeline.provenance import altered_regions, publish_provenance, shift_changes

    dubbed = [s for s in shots if s.dubbed]
    if not dubbed:
        return []
    covered = [s for s in dubbed if s.name in projects]
    if not covered:
        return ["no content credentials: no dubbed shot names its shot project, which describes the alteration"]
    changes: list[dict] = []
    for s in covered:
        changes += shift_changes(altered_regions(projects[s.name], 0, s.frames), s.start)
    publish_provenance(projects[covered[0].name], out, "mp4" if muxer == "mp4" else "prores", frames=(0, frames),
                       changes=changes)
    missing = [s.name for s in dubbed if s.project is None]
    return [f"the content credentials do not cover {', '.join(missing)} (no shot project)"] if missing else []


def delivery_notes(res: AssembleResult, codec: str, picture: Path) -> tuple[str, ...]:
    """One sentence per re-encoded run (with why) and one about the stem, for the log and the terminal."""
    notes = []
    for item in res.runs:
        r = item.run
        if item.mode == "encode":
            what = "picture" if r.source == Path(picture) else f"render of shot {r.label}"
            notes.append(f"frames {r.start}-{r.stop - 1} ({what}) were re-encoded to {codec}: {item.reason}")
    if res.audio.startswith("encoded"):
        notes.append(f"the stem was {res.audio} (a {codec} file cannot hold it as it is)")
    return tuple(notes)


__all__ = ["CODECS", "STATUSES", "DeliveryResult", "ShotCut", "check_shots", "delivery_runs", "delivery_notes",
           "picture_start_frame", "render_reel"]
