"""Lip events from the speech alignment, from the dubber's tracked lips, and their merge.

Three stages:

- :func:`lip_events` turns aligned (or recognised) phones into intervals: bilabial
  closures from /p b m/ (for a stop only the closure, before its burst), labiodentals
  from /f v/, and optionally rounding from /uw ow w uh oy/.
- :func:`lip_events_from_track` finds runs of closed lips during speech in a
  :class:`~vdub_studio.core.performance.FaceTrack` of the dubber. It does not depend on
  the language, so it is the leading source for dubs that are not in English. When the
  audio is given, run boundaries snap to the acoustic closure and release.
- :func:`merge_event_sources` combines the two.

All intervals are seconds on the audio's own clock (frame ``i`` of the track covers
``[i / fps, (i + 1) / fps)``); mapping onto the target timeline happens elsewhere.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np
from scipy.ndimage import maximum_filter1d

from vdub_studio.core.events import EventKind, EventSource, EventStatus, LipEvent
from vdub_studio.core.face_geometry import closed_threshold, is_closed, track_lip_gap, track_mouth_width
from vdub_studio.core.performance import FaceTrack
from vdub_studio.core.progress import Progress, null_progress
from vdub_studio.speech.align import SpeechAlignment
from vdub_studio.speech.refine import HOP, acoustic_features, find_burst

#: Phones that produce each kind of event.
PHONES_BY_KIND: dict[EventKind, frozenset[str]] = {
    EventKind.BILABIAL: frozenset({"P", "B", "M"}),
    EventKind.LABIODENTAL: frozenset({"F", "V"}),
    EventKind.ROUNDING: frozenset({"UW", "OW", "W", "UH", "OY"}),
}
_STRENGTH = {EventKind.BILABIAL: 1.0, EventKind.LABIODENTAL: 0.8, EventKind.ROUNDING: 0.5}
_STOPS = frozenset({"P", "B"})
#: Fraction of a stop phone taken as its closure when no audio shows the burst.
STOP_CLOSURE_FRACTION = 0.7
#: Note appended to the label of an event the other source contradicts.
DISAGREE_NOTE = "check: not seen on the lips"



def _kinds(kinds) -> tuple[EventKind, ...]:
    out = tuple(EventKind(k) for k in kinds)
    if not out:
        raise ValueError("kinds must name at least one event kind")
    return out


def _widen(start: float, end: float, min_duration: float, lo: float, hi: float) -> tuple[float, float]:
    if end - start >= min_duration:
        return start, end
    c = 0.5 * (start + end)
    start, end = c - min_duration / 2, c + min_duration / 2
    if start < lo:
        start, end = lo, lo + min_duration
    if end > hi:
        start, end = max(lo, hi - min_duration), hi
    return start, end


def lip_events(
    alignment: SpeechAlignment,
    *,
    samples: np.ndarray | None = None,
    rate: int | None = None,
    kinds: Iterable[EventKind | str] = (EventKind.BILABIAL, EventKind.LABIODENTAL),
    min_duration: float = 0.04,
    merge_gap: float = 0.02,
    progress: Progress | None = None,
) -> list[LipEvent]:
    """Lip events from aligned phones.

    Parameters
    ----------
    alignment : SpeechAlignment
        Output of :func:`~vdub_studio.speech.align_speech`.
    samples, rate : ndarray and int, optional
        The same audio. With it, the closure of a stop /p b/ ends at its burst;
        without it, at :data:`STOP_CLOSURE_FRACTION` of the phone.
    kinds : iterable of EventKind
        Which kinds to produce. Rounding is off by default.
    min_duration : float
        Shorter intervals are widened to this length around their centre (seconds).
    merge_gap : float
        Events of one kind closer than this are merged ("stop by": one closure).
    progress : Progress, optional

    Returns
    -------
    list of LipEvent
        Sorted by start, status AUTOMATIC, source ALIGNMENT or RECOGNITION.

    Examples
    --------
    >>> from vdub_studio.speech.align import Segment, SpeechAlignment
    >>> al = SpeechAlignment(words=(), phones=(Segment(0.1, 0.2, "M"), Segment(0.2, 0.3, "AA")),
    ...                      source="alignment", reliable=True)
    >>> [(e.kind.value, e.start, e.end) for e in lip_events(al)]
    [('bilabial', 0.1, 0.2)]
    """
    progress = progress or null_progress()
    if not isinstance(alignment, SpeechAlignment):
        raise TypeError(f"alignment must be a SpeechAlignment, got {type(alignment).__name__}")
    if min_duration < 0 or merge_gap < 0:
        raise ValueError("min_duration and merge_gap must not be negative")
    wanted = _kinds(kinds)
    feat = None
    if samples is not None:
        if rate is None:
            raise ValueError("rate is required with samples")
        feat = acoustic_features(np.asarray(samples, dtype=np.float32).reshape(-1), int(rate))
    source = EventSource.ALIGNMENT if alignment.source == "alignment" else EventSource.RECOGNITION
    base_conf = 0.9 if alignment.reliable else 0.4
    guessed = {w for w, _ in alignment.unknown_words}
    words = alignment.words
    phone_word = alignment.phone_word
    end_of_audio = alignment.duration or (alignment.phones[-1].end if alignment.phones else 0.0)
    raw: list[tuple[EventKind, float, float, str, float]] = []
    n = len(alignment.phones)
    for i, ph in enumerate(alignment.phones):
        if i % 200 == 0:
            progress.update(i, max(n, 1), "finding lip events")
        for kind in wanted:
            if ph.label not in PHONES_BY_KIND[kind]:
                continue
            start, end = ph.start, ph.end
            conf = base_conf
            if kind is EventKind.BILABIAL and ph.label in _STOPS and end - start > 0.02:
                burst = find_burst(feat, start, end) if feat is not None else None
                if burst is not None and burst - start >= 0.01:
                    end = burst
                else:
                    end = start + STOP_CLOSURE_FRACTION * (end - start)
                    conf *= 0.9
            word = ""
            if phone_word and i < len(phone_word) and 0 <= phone_word[i] < len(words):
                word = words[phone_word[i]].label
                if word in guessed:
                    conf *= 0.8
            label = f"{ph.label} ({word})" if word else ph.label
            raw.append((kind, start, end, label, conf))
    raw.sort(key=lambda r: (r[1], r[0].value))
    merged: list[list] = []
    for kind, start, end, label, conf in raw:
        prev = next((m for m in reversed(merged) if m[0] is kind), None)
        if prev is not None and start - prev[2] <= merge_gap:
            prev[2] = max(prev[2], end)
            prev[3] = prev[3] if label in prev[3] else f"{prev[3]} + {label}"
            prev[4] = min(prev[4], conf)
            continue
        merged.append([kind, start, end, label, conf])
    events = []
    for kind, start, end, label, conf in merged:
        start, end = _widen(start, end, min_duration, 0.0, max(end_of_audio, end))
        events.append(LipEvent(
            start=round(float(start), 4), end=round(float(end), 4), kind=kind, status=EventStatus.AUTOMATIC,
            strength=_STRENGTH[kind], source=source, label=label, confidence=round(conf, 3),
        ))
    progress.update(1, 1, "lip events found")
    return sorted(events, key=lambda e: (e.start, e.kind.value))


def speech_activity(samples: np.ndarray, rate: int, times: np.ndarray, *, margin_db: float = 25.0) -> np.ndarray:
    """Whether each time in ``times`` lies in speech (energy within ``margin_db`` of the loud part),
    dilated by 150 ms so that closures inside words count."""
    feat = acoustic_features(np.asarray(samples, dtype=np.float32).reshape(-1), int(rate))
    loud = np.percentile(feat.total, 95)
    active = feat.total > loud - margin_db
    k = int(round(0.15 / 0.005))
    active = maximum_filter1d(active, 2 * k + 1, mode="constant", cval=False)
    idx = np.clip(np.round((times - feat.times[0]) / 0.005).astype(int), 0, feat.times.size - 1)
    return active[idx]


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    padded = np.concatenate([[False], mask, [False]])
    d = np.diff(padded.astype(int))
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)))


def _snap(feat, t: float, window: float, sign: int) -> float:
    """Steepest fall (sign -1, closure) or rise (+1, release) of the mid-band energy near ``t``.

    The mid band (400-4000 Hz) falls both into a stop's silence and into a nasal murmur,
    and rises at a burst and at the end of a murmur.
    """
    a, b = feat.index(t - window), feat.index(t + window)
    if b - a < 3:
        return t
    seg = feat.mid[a:b + 1]
    d = sign * (seg[2:] - seg[:-2])
    k = int(np.argmax(d))
    return float(feat.times[a + k + 1]) if d[k] >= 6.0 else t


#: Length of the closure kept before a phrase-initial release (seconds).
ONSET_CLOSURE = 0.1


def _onset_release(feat, t_open: float, window: float, *, min_rise_db: float = 10.0) -> float | None:
    """The speech onset within ``window`` of ``t_open`` after a quiet stretch, or None.

    The onset is the steepest rise of the total energy there; it counts when the
    100 ms after it are at least ``min_rise_db`` louder than the 150 ms before.
    """
    if t_open - window - 0.15 < feat.times[0]:
        return None  # too near the start of the audio to see a quiet stretch before it
    a, b = feat.index(t_open - window), feat.index(t_open + window)
    before = feat.total[feat.index(t_open - 0.15):max(a, feat.index(t_open - 0.15) + 1)]
    if b - a < 3 or before.size == 0:
        return None
    seg = feat.total[a:b + 1]
    d = seg[2:] - seg[:-2]
    k = int(np.argmax(d))
    quiet = float(np.median(before))
    onset = a + k + 1
    # Sustained: the 100 ms after the onset are louder (a click of the opening lips is not).
    after = feat.total[onset:min(feat.total.size, onset + int(round(0.1 / HOP)))]
    if d[k] < min_rise_db / 2 or after.size == 0 or float(np.median(after)) - quiet < min_rise_db:
        return None
    return float(feat.times[onset])


def lip_events_from_track(
    track: FaceTrack,
    *,
    samples: np.ndarray | None = None,
    rate: int | None = None,
    threshold: float | None = None,
    min_duration: float = 0.04,
    max_duration: float = 0.35,
    min_width_ratio: float = 0.86,
    progress: Progress | None = None,
) -> list[LipEvent]:
    """Bilabial closures seen on the dubber's tracked lips.

    A closure is a run of frames whose lips are closed
    (:func:`~vdub_studio.core.face_geometry.is_closed`: the inner-lip gap at most a
    threshold adapted to the person,
    :func:`~vdub_studio.core.face_geometry.closed_threshold`), that is open on both
    sides, no longer than ``max_duration`` (longer runs are rests), and, when audio is
    given, inside speech. With audio, its start snaps to the steepest energy fall (the
    closure) and its end to the steepest rise (the burst or the end of the murmur)
    within one frame. Also with audio, a rest (closed from the clip start, or longer
    than ``max_duration``) whose opening coincides with the speech onset (within one
    frame) ends in a phrase-initial bilabial: its last :data:`ONSET_CLOSURE` seconds
    become an event ending at the onset.

    Parameters
    ----------
    track : FaceTrack
        The dubber's capture.
    samples, rate : ndarray and int, optional
        The dubber's audio on the same clock as the track.
    threshold : float, optional
        Closed-lip gap as a fraction of mouth width; adaptive when None.
    min_duration, max_duration : float
        Shorter runs are widened to ``min_duration``; longer runs than ``max_duration``
        are not events.
    min_width_ratio : float
        Runs whose mouth is narrower than this fraction of the person's median mouth
        width are rounding (the near-closed, puckered lips of /w/), not closures. On the
        GRID clips /w/ measured 0.81-0.83, bilabials 0.91-0.98.
    progress : Progress, optional

    Returns
    -------
    list of LipEvent
        Kind BILABIAL, source VISUAL, status AUTOMATIC.
    """
    progress = progress or null_progress()
    if not isinstance(track, FaceTrack):
        raise TypeError(f"track must be a FaceTrack, got {type(track).__name__}")
    if track.n_frames == 0 or not track.valid.any():
        return []
    if samples is not None and rate is None:
        raise ValueError("rate is required with samples")
    progress.update(0.0, message="measuring the lip gap")
    gap = track_lip_gap(track)
    width = track_mouth_width(track)
    width_ratio = width / np.nanmedian(width) if np.isfinite(width).any() else np.ones_like(width)
    thr = closed_threshold(gap) if threshold is None else float(threshold)
    closed = is_closed(gap, thr)
    fps = float(track.fps)
    times = (np.arange(track.n_frames) + 0.5) / fps
    feat = None
    if samples is not None:
        x = np.asarray(samples, dtype=np.float32).reshape(-1)
        in_speech = speech_activity(x, int(rate), times)
        feat = acoustic_features(x, int(rate))
    else:
        in_speech = np.ones(track.n_frames, dtype=bool)
    duration = track.n_frames / fps
    events: list[LipEvent] = []
    for a, b in _runs(closed):
        if b == track.n_frames or not np.isfinite(gap[b]):
            continue  # not seen opening
        start, end = a / fps, b / fps
        label = "closed lips"
        if a == 0 or end - start > max_duration or not np.isfinite(gap[a - 1]):
            # A rest. With audio, lips that open exactly when the speech starts held a
            # phrase-initial bilabial: keep the last part of the rest as its closure.
            onset = _onset_release(feat, end, 1.0 / fps) if feat is not None else None
            if onset is None:
                continue
            start, end, label = max(start, onset - ONSET_CLOSURE), onset, "closed lips (speech onset)"
        elif not in_speech[a:b].any():
            continue
        if float(np.nanmedian(width_ratio[a:b])) < min_width_ratio:
            continue  # puckered, not pressed: rounding
        if feat is not None and label == "closed lips":
            start = _snap(feat, start, 1.0 / fps, -1)
            end = _snap(feat, end, 1.0 / fps, +1)
            if end <= start:
                start, end = a / fps, b / fps
        start, end = _widen(start, end, min_duration, 0.0, duration)
        depth = float(np.nanmin(gap[a:b]))
        conf = float(np.clip(1.0 - depth / thr, 0.2, 1.0)) if thr > 0 else 0.5
        if b - a == 1:
            conf *= 0.8
        events.append(LipEvent(
            start=round(float(start), 4), end=round(float(end), 4), kind=EventKind.BILABIAL,
            status=EventStatus.AUTOMATIC, strength=1.0, source=EventSource.VISUAL,
            label=label, confidence=round(conf, 3),
        ))
    progress.update(1.0, message="visual lip events found")
    return events


def _overlap(a: LipEvent, b: LipEvent, tolerance: float) -> bool:
    return a.kind is b.kind and a.start - tolerance < b.end and b.start - tolerance < a.end


#: A lip-teeth contact needs the lower lip at the upper teeth. A recognised /f v/ during
#: which the dubber's inner-lip gap never comes below this multiple of their closed-lip
#: threshold is contradicted by the lips. Measured on the 512x512 clips: the recognised
#: /f v/ where the speaker's mouth stood open had gaps of 3.5-3.8x the threshold, the
#: plausible ones at most 1.3x.
LABIODENTAL_GAP_FACTOR = 2.5


def drop_open_mouth_labiodentals(events: Sequence[LipEvent], track: FaceTrack, *,
                                 factor: float = LABIODENTAL_GAP_FACTOR,
                                 slack_frames: int = 1) -> list[LipEvent]:
    """The events without the labiodentals that the dubber's lips contradict.

    For a labiodental event, the smallest inner-lip gap of ``track`` over the
    event (``slack_frames`` each side) is compared with ``factor`` times the
    person's closed-lip threshold
    (:func:`~vdub_studio.core.face_geometry.closed_threshold`); above it, the mouth
    stood open the whole time and the event is dropped. Other events, and
    labiodentals over frames without a face, are kept. Times are on the track's
    clock.

    Parameters
    ----------
    events : sequence of LipEvent
    track : FaceTrack
        The dubber's capture.
    factor : float
    slack_frames : int

    Returns
    -------
    list of LipEvent
    """
    gap = track_lip_gap(track)
    limit = factor * closed_threshold(gap)
    fps, n = float(track.fps), len(gap)
    out = []
    for e in events:
        if e.kind is EventKind.LABIODENTAL and limit > 0:
            a = max(int(np.floor(e.start * fps)) - slack_frames, 0)
            b = min(int(np.ceil(e.end * fps)) + slack_frames, n)
            seen = gap[a:b][np.isfinite(gap[a:b])]
            if seen.size and float(seen.min()) > limit:
                continue
        out.append(e)
    return out


def merge_event_sources(
    audio_events: Sequence[LipEvent],
    visual_events: Sequence[LipEvent],
    *,
    language_is_english: bool,
    tolerance: float = 0.04,
) -> list[LipEvent]:
    """Combine events from the audio and from the dubber's lips.

    With an English dub (and its script), the alignment leads: every audio event is
    kept; one that a visual event confirms gets a higher confidence, one that none
    confirms is flagged (its confidence halves and its label gains
    :data:`DISAGREE_NOTE`). Visual events without an audio counterpart are dropped.

    For any other language the visual source leads: every visual event is kept, with a
    higher confidence where the (English-model) audio agrees; audio events are used only
    where the two overlap. Events of kinds the visual source cannot see (labiodental,
    rounding) pass through from the audio unchanged, except where they overlap a visual
    event: the lips were seen closed there.

    Parameters
    ----------
    audio_events, visual_events : sequence of LipEvent
    language_is_english : bool
    tolerance : float
        Events this close (seconds) count as agreeing.

    Returns
    -------
    list of LipEvent
        Sorted by start.
    """
    visual_kinds = {e.kind for e in visual_events} or {EventKind.BILABIAL}
    out: list[LipEvent] = []

    def boost(c: float) -> float:
        return round(min(1.0, c + 0.5 * (1.0 - c)), 3)

    if language_is_english:
        for e in audio_events:
            if e.kind not in visual_kinds or not visual_events:
                out.append(e)
                continue
            if any(_overlap(e, v, tolerance) for v in visual_events):
                out.append(e.with_(confidence=boost(e.confidence)))
            else:
                label = f"{e.label} [{DISAGREE_NOTE}]" if e.label else f"[{DISAGREE_NOTE}]"
                out.append(e.with_(confidence=round(e.confidence * 0.5, 3), label=label))
    else:
        for v in visual_events:
            agree = [a for a in audio_events if _overlap(v, a, tolerance)]
            if agree:
                label = f"{v.label} ({', '.join(a.label for a in agree)})"
                out.append(v.with_(confidence=boost(v.confidence), label=label))
            else:
                out.append(v)
        # kinds the lips cannot confirm pass through, except where the lips were seen
        # closed: a lip-teeth contact cannot happen inside a closure
        out.extend(e for e in audio_events if e.kind not in visual_kinds
                   and not any(e.start < v.end and v.start < e.end for v in visual_events))
    return sorted(out, key=lambda e: (e.start, e.kind.value))
