"""TextGrid exchange of words, phones and lip events (Praat's format, through praatio).

A file written here has interval tiers ``words``, ``phones`` and ``events`` (plus
``events 2``, ``events 3`` ... when events overlap). An event interval's text encodes
its fields, kind first::

    bilabial|verified|strength=1|source=alignment|confidence=0.9|label=B (bobby)

Reading accepts such labels, and also hand-made ones: a bare kind (``bilabial``,
``labiodental``, ``rounding``), optionally followed by a status
(``bilabial|verified``), or a phone (``p``, ``b``, ``m``, ``f``, ``v``). Events read
without a source are marked IMPORTED; without a status, EDITED (a person made them).
"""

from __future__ import annotations

import tempfile
from collections.abc import Sequence
from pathlib import Path

from vdub_studio.core.atomic import atomic_path
from vdub_studio.core.errors import SpeechError
from vdub_studio.core.events import EventKind, EventSource, EventStatus, LipEvent
from vdub_studio.speech.align import Segment

WORDS_TIER = "words"
PHONES_TIER = "phones"
EVENTS_TIER = "events"

_ALIASES = {
    "p": EventKind.BILABIAL, "b": EventKind.BILABIAL, "m": EventKind.BILABIAL,
    "closure": EventKind.BILABIAL, "bilabial": EventKind.BILABIAL,
    "f": EventKind.LABIODENTAL, "v": EventKind.LABIODENTAL, "labiodental": EventKind.LABIODENTAL,
    "rounding": EventKind.ROUNDING, "round": EventKind.ROUNDING, "pucker": EventKind.ROUNDING,
}


def _fmt(x: float) -> str:
    return repr(round(float(x), 6))


def encode_event_label(e: LipEvent) -> str:
    """The interval text of an event.

    Examples
    --------
    >>> from vdub_studio.core.events import LipEvent
    >>> encode_event_label(LipEvent(0.1, 0.2, "bilabial", "verified", label="B"))
    'bilabial|verified|strength=1.0|source=alignment|confidence=1.0|label=B'
    """
    return (f"{e.kind.value}|{e.status.value}|strength={_fmt(e.strength)}|source={e.source.value}"
            f"|confidence={_fmt(e.confidence)}|label={e.label}")


def decode_event_label(text: str, start: float, end: float) -> LipEvent:
    """Inverse of :func:`encode_event_label`, lenient with hand-made labels."""
    head, sep, label = text.partition("|label=")
    parts = [p.strip() for p in head.split("|")]
    kind_txt = parts[0].lower()
    if kind_txt not in _ALIASES:
        raise SpeechError(f"the event label {text!r} does not start with an event kind (bilabial, labiodental, rounding)")
    fields: dict = {"kind": _ALIASES[kind_txt], "status": EventStatus.EDITED,
                    "source": EventSource.IMPORTED, "label": label if sep else ""}
    for p in parts[1:]:
        key, eq, value = p.partition("=")
        try:
            if not eq:
                fields["status"] = EventStatus(key.lower())
            elif key == "strength":
                fields["strength"] = float(value)
            elif key == "source":
                fields["source"] = EventSource(value)
            elif key == "confidence":
                fields["confidence"] = float(value)
        except ValueError:
            raise SpeechError(f"the event label {text!r} has an unreadable field {p!r}") from None
    try:
        return LipEvent(start=float(start), end=float(end), **fields)
    except ValueError as exc:
        raise SpeechError(f"the event {text!r} at {start:.3f} s is invalid: {exc}") from None


def _tier_entries(segs: Sequence[tuple[float, float, str]], name: str, duration: float):
    entries = []
    last_end = 0.0
    for start, end, label in sorted(segs, key=lambda s: s[0]):
        if start < -1e-9 or end > duration + 1e-9:
            raise ValueError(f"{name} interval {label!r} [{start}, {end}] lies outside [0, {duration}]")
        if start < last_end - 1e-9:
            raise ValueError(f"{name} interval {label!r} at {start} overlaps the previous one")
        if end - start > 1e-9 and label:
            entries.append((round(float(start), 6), round(float(end), 6), label))
        last_end = end
    return entries


def _event_layers(events: Sequence[LipEvent]) -> list[list[LipEvent]]:
    layers: list[list[LipEvent]] = []
    for e in sorted(events, key=lambda e: (e.start, e.end)):
        for layer in layers:
            if layer[-1].end <= e.start + 1e-9:
                layer.append(e)
                break
        else:
            layers.append([e])
    return layers or [[]]


def write_textgrid(
    path: str | Path,
    *,
    words: Sequence[Segment] = (),
    phones: Sequence[Segment] = (),
    events: Sequence[LipEvent] = (),
    duration: float,
    replace: bool = True,
) -> None:
    """Write words, phones and lip events to a Praat TextGrid (atomically; ``replace``: over an existing file).

    Parameters
    ----------
    path : path
        Target ``.TextGrid`` file.
    words, phones : sequence of Segment
        Non-overlapping intervals each.
    events : sequence of LipEvent
        Overlapping events go to extra tiers ``events 2``, ...
    duration : float
        Length of the audio in seconds (the TextGrid's end).
    """
    from praatio import textgrid
    from praatio.data_classes.interval_tier import IntervalTier

    duration = float(duration)
    if not duration > 0:
        raise ValueError(f"duration must be positive, got {duration}")
    tg = textgrid.Textgrid(minTimestamp=0.0, maxTimestamp=duration)
    tg.addTier(IntervalTier(WORDS_TIER, _tier_entries([(s.start, s.end, s.label) for s in words], "word", duration),
                            0.0, duration))
    tg.addTier(IntervalTier(PHONES_TIER, _tier_entries([(s.start, s.end, s.label) for s in phones], "phone",
                                                       duration), 0.0, duration))
    for k, layer in enumerate(_event_layers(events)):
        name = EVENTS_TIER if k == 0 else f"{EVENTS_TIER} {k + 1}"
        segs = [(e.start, e.end, encode_event_label(e)) for e in layer]
        tg.addTier(IntervalTier(name, _tier_entries(segs, "event", duration), 0.0, duration))
    with atomic_path(Path(path), replace=replace) as tmp:
        tg.save(str(tmp), format="long_textgrid", includeBlankSpaces=True, reportingMode="silence")


def read_textgrid(path: str | Path, *, require_events: bool = False,
                  ) -> tuple[list[Segment], list[Segment], list[LipEvent]]:
    """Read words, phones and lip events from a TextGrid.

    Tiers are found by name (``words``/``word``, ``phones``/``phone``, ``events*``);
    missing tiers give empty lists, except that with ``require_events`` a file
    without an events tier raises :class:`SpeechError` (importing it would wipe
    every event).

    Returns
    -------
    words, phones : list of Segment
    events : list of LipEvent
        Sorted by start.

    Raises
    ------
    SpeechError
        If the file is missing or not a TextGrid, or an event label cannot be read.
    """
    from praatio import textgrid

    p = Path(path)
    if not p.exists():
        raise SpeechError(f"TextGrid file not found: {p}")
    if p.is_dir():
        raise SpeechError(f"{p} is a folder, not a TextGrid file")
    try:
        if p.is_file():
            tg = textgrid.openTextgrid(str(p), includeEmptyIntervals=False, reportingMode="silence",
                                       duplicateNamesMode="rename")
        else:  # a pipe or process substitution: praatio reads a file by name, more than once
            with tempfile.TemporaryDirectory() as d:
                copy = Path(d) / "piped.TextGrid"
                copy.write_bytes(p.read_bytes())
                tg = textgrid.openTextgrid(str(copy), includeEmptyIntervals=False, reportingMode="silence",
                                           duplicateNamesMode="rename")
    except Exception:  # praatio raises assorted errors (IndexError, ValueError, ...) on malformed files
        raise SpeechError(f"{p} is not a readable TextGrid: Praat's long or short text format is expected "
                          "(File type = \"ooTextFile\", Object class = \"TextGrid\")") from None
    words: list[Segment] = []
    phones: list[Segment] = []
    events: list[LipEvent] = []
    for name in tg.tierNames:
        tier = tg.getTier(name)
        low = name.strip().lower()
        if not hasattr(tier, "entries") or tier.entries and len(tier.entries[0]) != 3:
            continue
        entries = [(float(e[0]), float(e[1]), str(e[2]).strip()) for e in tier.entries]
        if low in ("words", "word"):
            words = [Segment(s, e, lab) for s, e, lab in entries if lab]
        elif low in ("phones", "phone"):
            phones = [Segment(s, e, lab) for s, e, lab in entries if lab]
        elif low.startswith("event"):
            events.extend(decode_event_label(lab, s, e) for s, e, lab in entries if lab)
    interval_tiers = [n for n in tg.tierNames if getattr(tg.getTier(n), "tierType", "") == "IntervalTier"]
    if require_events and not any(n.strip().lower().startswith("event") for n in interval_tiers):
        names = ", ".join(repr(n) for n in tg.tierNames) or "none"
        raise SpeechError(f"{p} has no events interval tier (its tiers: {names}); nothing was imported")
    events.sort(key=lambda e: (e.start, e.kind.value))
    return words, phones, events
