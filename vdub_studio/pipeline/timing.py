"""Where the dub and the dubber's clip sit on the target's timeline (docs/architecture.md, "Timing").

The audio is the master and the picture follows it:

- a dub stem (``--dub-audio``) is conformed to the picture. Its sample 0 is the
  target's first frame, or, where both carry a source timecode, it sits at the
  difference of the two. It is never shifted or trimmed;
- the dubber's clip is placed on that timeline by finding its own audio in the
  stem (:func:`~vdub_studio.media.audio_match.match_audio`, sample-exact); a
  take whose audio is not in the stem is refused;
- with no stem the dubber clip's audio is the dub, and the clip starts with the
  target (offset 0);
- an offset the editor set (``dubber_offset_s``) places the dubber clip; with no
  stem its audio moves with it, a stem never moves.

"Line the dub up with the actor's own speech" (:func:`suggest_offset`, from the
voice-activity envelopes) is only a suggestion: it is shown with its
confidence and applied on request (:func:`apply_offset_request`), never when
its confidence is below :data:`MIN_SUGGESTION_CONFIDENCE`.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from vdub_studio.core.errors import MediaError, VdubError
from vdub_studio.core.project import Project
from vdub_studio.media import probe, read_audio
from vdub_studio.media.audio_match import AudioMatch, match_audio
from vdub_studio.media.timecode import start_of_day
from vdub_studio.pipeline.cache import StageCache, stage_key
from vdub_studio.synthesis.timeline import estimate_offset

MATCH_VERSION = 1
#: Normalised correlation below which a take's audio is not taken to be in the stem
#: (unrelated speech measures 0.05-0.1; a take mixed 6 dB under another voice 0.35).
MIN_MATCH = 0.25
#: The best place must beat any other place by this factor, or the take fits two places.
MIN_MATCH_MARGIN = 1.5
#: A suggested offset is applied only at or above this confidence (real unrelated pairs: 0.02-0.1).
MIN_SUGGESTION_CONFIDENCE = 0.5
#: Largest offset the suggestion searches (seconds, either sign).
SUGGESTION_RANGE_S = 2.0

#: Placements (or why there is none) and stem starts, by media content and offsets: the viewers ask every frame.
_MEMO: dict[tuple, object] = {}


@dataclass(frozen=True)
class Placement:
    """The dub and the dubber clip on the target timeline.

    Attributes
    ----------
    dub_start_s : float
        Where the dub's sample 0 is (seconds; negative: the dub starts before the target).
    dubber_start_s : float
        Where the dubber clip's first frame is.
    how : str
        How ``dubber_start_s`` was found, in words.
    confidence : float or None
        Normalised correlation of the take's audio with the stem at its place
        (None when nothing was matched).
    lag_samples : int or None
        The stem sample at which the take's sample 0 sits.
    rate : int or None
        The stem's sample rate (the unit of ``lag_samples``).
    stem_by_timecode : bool
        The stem was placed by the timecodes of the stem and the target.
    """

    dub_start_s: float
    dubber_start_s: float
    how: str
    confidence: float | None = None
    lag_samples: int | None = None
    rate: int | None = None
    stem_by_timecode: bool = False


@dataclass(frozen=True)
class Suggestion:
    """Where the dub would line up with the actor's own speech (a suggestion, never applied by itself).

    Attributes
    ----------
    offset_s : float or None
        The suggested dubber offset (None: nothing to suggest, ``note`` says why).
    confidence : float
        In [0, 1]; the offset is applied on request only from :data:`MIN_SUGGESTION_CONFIDENCE`.
    note : str
    """

    offset_s: float | None
    confidence: float
    note: str = ""

    @property
    def usable(self) -> bool:
        """Whether the suggestion may be applied."""
        return self.offset_s is not None and self.confidence >= MIN_SUGGESTION_CONFIDENCE


def stem_start(target: Path, stem: Path) -> tuple[float, bool]:
    """Where the stem's sample 0 sits on the target's timeline, and whether timecodes placed it."""
    t0, s0 = start_of_day(target), start_of_day(stem)
    if t0 is None or s0 is None:
        return 0.0, False
    return s0 - t0, True


def measure_take(dubber: Path, stem: Path) -> AudioMatch:
    """The best place of the dubber take's audio (sample 0 = its first frame) in the stem, as an AudioMatch,
    at the stem's rate, whatever its confidence."""
    stem_samples, rate = read_audio(stem, rate=None, mono=True)
    take, _ = read_audio(dubber, rate=rate, mono=True)
    if take.size == 0 or stem_samples.size == 0:
        raise MediaError(f"the dubber take {dubber} cannot be placed: it or the dub stem has no samples")
    return match_audio(take, stem_samples, rate)


def match_take(dubber: Path, stem: Path) -> AudioMatch:
    """Where the dubber take's audio sits in the stem (:func:`measure_take`), checked.

    Raises
    ------
    MediaError
        If the take's audio is not in the stem (or fits two places equally well).
    """
    m = measure_take(dubber, stem)
    check_match(m, dubber, stem)
    return m


def check_match(m: AudioMatch, dubber: Path, stem: Path) -> None:
    """Raise :class:`MediaError` unless the AudioMatch ``m`` places the take."""
    if m.confidence < MIN_MATCH:
        raise MediaError(f"the dubber take {Path(dubber).name} does not match the dub stem {Path(stem).name} "
                         f"(best correlation {m.confidence:.2f}, needs {MIN_MATCH}): is it the take of this shot? "
                         "(--offset SECONDS places a take by hand)")
    if m.confidence < MIN_MATCH_MARGIN * m.runner_up:
        raise MediaError(f"the dubber take {Path(dubber).name} fits two places in the dub stem {Path(stem).name} "
                         f"(correlation {m.confidence:.2f} and {m.runner_up:.2f}); place it with --offset SECONDS")


def _dubber_has_audio(project: Project) -> bool:
    return probe(project.dubber_path()).has_audio


def _cached_match(project: Project):
    cache = StageCache(project.cache_dir)
    key = stage_key("match_take", MATCH_VERSION, inputs=[project.dub_audio.sha256, project.dubber.sha256])
    hit = cache.get(key)
    if hit is not None:
        m = AudioMatch(lag=int(hit["lag"]), rate=int(hit["rate"]), confidence=float(hit["confidence"]),
                       runner_up=float(hit["runner_up"]), overlap=int(hit["overlap"]))
        check_match(m, project.dubber_path(), project.dub_audio_path())
        return m
    m = match_take(project.dubber_path(), project.dub_audio_path())
    cache.put(key, {k: np.asarray(getattr(m, k)) for k in ("lag", "rate", "confidence", "runner_up", "overlap")})
    return m


def placement(project: Project) -> Placement:
    """The project's dub and dubber clip on the target timeline (the match is cached by content).

    Remembered per media content and editor offset (a failure too), since the
    viewers ask for it every frame.

    Raises
    ------
    MediaError
        If the dubber take's audio is not in the stem.
    """
    key = (str(project.folder), project.target.sha256, project.dubber.sha256,
           None if project.dub_audio is None else project.dub_audio.sha256, project.params.dubber_offset_s,
           project.shot)
    hit = _MEMO.get(key)
    if hit is None:
        if len(_MEMO) > 64:
            _MEMO.clear()
        try:
            hit = _MEMO[key] = _placement(project)
        except MediaError as exc:   # a take not in the stem is not matched again at every frame
            _MEMO[key] = exc
            raise
    if isinstance(hit, MediaError):
        raise MediaError(str(hit))
    return hit


def _shot(project: Project) -> dict:
    """The placement of a shot of a longer clip as a dict (empty for a shot of its own)."""
    return {} if project.shot is None else project.shot.to_dict()


def dub_start(project: Project) -> tuple[float, bool]:
    """Where the dub's sample 0 sits on the target timeline, and whether timecodes placed it.

    Never needs the take's match: a stem's place depends on the stem and the
    target alone; without a stem the dub is the dubber clip's audio and sits
    where the clip does (the editor's offset, or 0).
    """
    shot = _shot(project)
    if project.dub_audio is None:
        user = project.params.dubber_offset_s
        return float(shot.get("dubber_start_s", 0.0) if user is None else user), False
    if "stem_start_s" in shot:   # a shot of a longer clip: placed by the clip's shot list
        return float(shot["stem_start_s"]), False
    key = ("stem", project.target.sha256, project.dub_audio.sha256, str(project.target_path()),
           str(project.dub_audio_path()))
    hit = _MEMO.get(key)
    if hit is None:
        hit = _MEMO[key] = stem_start(project.target_path(), project.dub_audio_path())
    return hit


def _placement(project: Project) -> Placement:
    user = project.params.dubber_offset_s
    shot = _shot(project)
    if project.dub_audio is None:
        if user is not None:
            return Placement(float(user), float(user), "set by the editor (the dubber clip's audio moves with it)")
        if "dubber_start_s" in shot:
            x = float(shot["dubber_start_s"])
            return Placement(x, x, "a shot of a longer clip: the dubber clip's audio is the dub and starts with "
                                   "that clip")
        return Placement(0.0, 0.0, "no dub stem: the dubber clip's audio is the dub and starts with the target")
    start, by_tc = dub_start(project)
    if user is None and "dubber_start_s" in shot:
        conf = shot.get("placement_confidence")
        return Placement(start, float(shot["dubber_start_s"]), "a shot of a longer clip: placed in that clip's stem",
                         confidence=None if conf is None else float(conf))
    stem_how = "the stem placed by timecode" if by_tc else "the stem starts with the target"
    if user is not None:
        return Placement(start, float(user), f"set by the editor; {stem_how}, never moved", stem_by_timecode=by_tc)
    if not _dubber_has_audio(project):
        return Placement(start, 0.0, f"the dubber take has no audio: it starts with the target; {stem_how}",
                         stem_by_timecode=by_tc)
    m = _cached_match(project)
    return Placement(start, start + m.seconds, f"the take's audio found in the stem; {stem_how}",
                     confidence=float(m.confidence), lag_samples=int(m.lag), rate=int(m.rate), stem_by_timecode=by_tc)


def check_take(target: Path, dubber: Path, stem: Path, *, match: bool = True) -> None:
    """Before any work: raise :class:`MediaError` if the stem placed by timecode does not reach
    the shot, or (with ``match``) a take with audio is not in the stem."""
    start, by_tc = stem_start(target, stem)
    if by_tc:
        samples, rate = read_audio(stem, rate=16000)
        end, shot = start + len(samples) / rate, probe(target).duration
        if end <= 0 or start >= shot:
            raise MediaError(f"the dub stem {Path(stem).name} does not reach the shot by timecode "
                             f"(it covers {start:+.2f}..{end:+.2f} s of a {shot:.2f} s shot)")
    if match and probe(dubber).has_audio:
        match_take(dubber, stem)


def suggest_offset(project: Project) -> Suggestion:
    """Where the dubber clip would line up with the actor's own speech (voice-activity envelopes)."""
    if project.dub_audio is not None:
        return Suggestion(None, 0.0, "the dub stem is conformed to the picture: it is not moved")
    if not probe(project.target_path()).has_audio:
        return Suggestion(None, 0.0, "the target has no audio to line the dub up with")
    tgt, rate = read_audio(project.target_path(), rate=16000)
    dub, _ = read_audio(project.dub_audio_path(), rate=16000)
    est = estimate_offset(tgt, dub, rate, max_offset_s=SUGGESTION_RANGE_S)
    if abs(est.seconds) >= 0.95 * SUGGESTION_RANGE_S:
        return Suggestion(None, 0.0, "the voice envelopes do not pin an offset down")
    note = "" if est.confidence >= MIN_SUGGESTION_CONFIDENCE else \
        f"low confidence (below {MIN_SUGGESTION_CONFIDENCE}): not applied"
    return Suggestion(round(float(est.seconds), 4), round(float(est.confidence), 3), note)


def suggestion_summary(project: Project) -> dict:
    """The suggestion as JSON-ready figures for the analysis summary."""
    s = suggest_offset(project)
    return {"suggested_offset_s": s.offset_s, "suggestion_confidence": s.confidence, "suggestion_note": s.note}


def placement_summary(project: Project) -> dict:
    """The placement as JSON-ready figures for the analysis summary and ``info``."""
    p = placement(project)
    out = {"dubber_offset_s": round(p.dubber_start_s, 6), "dub_start_s": round(p.dub_start_s, 6),
           "placement": p.how}
    if p.confidence is not None:
        out["placement_confidence"] = round(p.confidence, 3)
    if p.lag_samples is not None:
        out.update(placement_lag_samples=p.lag_samples, placement_rate=p.rate)
    return out


def parse_offset_request(text: str | None) -> float | str | None:
    """``--offset``'s value: ``"auto"``, seconds as a float, or None; raises VdubError otherwise."""
    if text is None:
        return None
    if text.strip().lower() == "auto":
        return "auto"
    try:
        value = float(text)
    except ValueError:
        raise VdubError(f"--offset takes SECONDS or auto, got {text!r}") from None
    if value != value or abs(value) > 3600:
        raise VdubError(f"--offset {text!r} is not a usable number of seconds")
    return value


def apply_offset_request(project: Project, request: float | str | None) -> float | None:
    """Set the dubber offset the user asked for (seconds, or ``"auto"``: the suggestion); return it.

    Raises
    ------
    VdubError
        ``"auto"`` with a stem, or with a suggestion below :data:`MIN_SUGGESTION_CONFIDENCE`.
    """
    if request is None:
        return None
    if request == "auto":
        s = suggest_offset(project)
        if s.offset_s is None:
            raise VdubError(f"--offset auto: no offset to suggest ({s.note})")
        if not s.usable:
            raise VdubError(f"--offset auto: the suggested offset {s.offset_s:+.3f} s has confidence "
                            f"{s.confidence:.2f}, below {MIN_SUGGESTION_CONFIDENCE}; give --offset SECONDS to place it")
        value = float(s.offset_s)
    else:
        value = float(request)
    if project.params.dubber_offset_s != value:
        project.params = replace(project.params, dubber_offset_s=value)
    return value
