"""Lip events that the sound itself confirms, for dubs without a dubber video.

With a dubber video, recognised phones are checked against the dubber's lips
(:mod:`vdub_studio.speech.events`). With a stem alone there are no lips to see,
so a recognised event (phone recognition without a script, or a dub in a
language the English phone model does not know) is kept only where the
acoustic cue of its articulation is there (:mod:`vdub_studio.speech.refine`):

- a stop /p b/: a closure (the high band at least ``min_rise_db`` below what
  follows) and a release burst inside or just after the event
  (:func:`~vdub_studio.speech.refine.find_burst`);
- a nasal /m/: a murmur, the mid band (400-4000 Hz) at least ``min_murmur_db``
  below the louder of the 60 ms on each side, with the low band (voicing) kept;
- a labiodental /f v/: frication, a high band above the mid band by more than
  the speech's median tilt.

What cannot be seen is not invented: the English acoustic model cannot tell a
bilabial from an alveolar stop in every language, so these events keep their
recognised kind and a lowered confidence, and the editor's events decide the rest.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from vdub_studio.core.events import EventKind, LipEvent
from vdub_studio.speech.refine import acoustic_features, find_burst


def _murmur(feat, start: float, end: float, min_murmur_db: float) -> bool:
    a, b = feat.index(start), feat.index(end)
    if b <= a:
        b = a + 1
    mid_in = float(np.median(feat.mid[a:b + 1]))
    left = feat.mid[feat.index(start - 0.06):a + 1]
    right = feat.mid[b:feat.index(end + 0.06) + 1]
    around = max(float(np.median(left)) if left.size else -np.inf, float(np.median(right)) if right.size else -np.inf)
    low_in = float(np.median(feat.low[a:b + 1]))
    return around - mid_in >= min_murmur_db and low_in > float(np.percentile(feat.low, 30))


def confirmed_by_acoustics(events: Sequence[LipEvent], samples: np.ndarray, rate: int, *,
                           min_rise_db: float = 8.0, min_murmur_db: float = 4.0,
                           slack_s: float = 0.03) -> list[LipEvent]:
    """The events whose articulation the audio shows (see the module docstring).

    Parameters
    ----------
    events : sequence of LipEvent
        Events on the audio's clock (seconds).
    samples : ndarray, shape (n,)
        Mono audio.
    rate : int
    min_rise_db, min_murmur_db : float
        Evidence thresholds of a stop's burst and of a nasal murmur.
    slack_s : float
        The burst may come this late after the event's end (the closure ends at it).

    Returns
    -------
    list of LipEvent
        The confirmed events, their confidence multiplied by 0.8 (the kind is
        recognised, not seen); rounding events pass through.

    Examples
    --------
    >>> rate = 16000
    >>> t = np.arange(rate // 2) / rate
    >>> x = (0.3 * np.sin(2 * np.pi * 220 * t)).astype(np.float32)
    >>> x[3200:4800] = 0.0                                      # 100 ms of closure
    >>> x[4800:5000] += np.random.default_rng(0).normal(0, 0.5, 200).astype(np.float32)  # burst
    >>> ev = [LipEvent(0.2, 0.31, label="P"), LipEvent(0.05, 0.12, label="B")]
    >>> [e.start for e in confirmed_by_acoustics(ev, x, rate)]
    [0.2]
    """
    if not events:
        return []
    feat = acoustic_features(np.asarray(samples, dtype=np.float32).reshape(-1), int(rate))
    loud = feat.total > np.percentile(feat.total, 95) - 30.0
    tilt = feat.high - feat.mid
    speech_tilt = float(np.median(tilt[loud])) if loud.any() else 0.0
    out = []
    for e in events:
        ok = True
        phone = (e.label or "").split(" ")[0].upper()
        if e.kind is EventKind.BILABIAL:
            if phone == "M" or (phone not in ("P", "B") and _murmur(feat, e.start, e.end, min_murmur_db)):
                ok = _murmur(feat, e.start, e.end, min_murmur_db)
            else:
                ok = find_burst(feat, e.start - 0.01, e.end + slack_s, min_rise_db=min_rise_db) is not None
        elif e.kind is EventKind.LABIODENTAL:
            a, b = feat.index(e.start), feat.index(e.end)
            ok = float(np.median(tilt[a:b + 1])) > speech_tilt + 3.0
        if ok:
            out.append(e if e.kind is EventKind.ROUNDING else e.with_(confidence=round(e.confidence * 0.8, 3)))
    return out
