"""Recognised lip events kept only where the sound shows the articulation."""

import numpy as np

from vdub_studio.core.events import EventKind, LipEvent
from vdub_studio.speech.acoustic_events import confirmed_by_acoustics

RATE = 16000


def _vowel(seconds, f0=180.0, seed=0):
    t = np.arange(int(seconds * RATE)) / RATE
    x = sum(np.sin(2 * np.pi * f0 * k * t) / k for k in range(1, 20))
    return (0.2 * x / np.abs(x).max()).astype(np.float32)


def test_stop_with_closure_and_burst_is_kept_and_one_inside_a_vowel_is_dropped():
    x = _vowel(0.8)
    x[4000:5600] = 0.0                                               # 0.25-0.35 s: closure silence
    x[5600:5800] += np.random.default_rng(1).normal(0, 0.4, 200).astype(np.float32)  # burst
    events = [LipEvent(0.25, 0.35, label="P"), LipEvent(0.55, 0.62, label="B")]
    kept = confirmed_by_acoustics(events, x, RATE)
    assert [e.start for e in kept] == [0.25]
    assert kept[0].confidence < events[0].confidence                 # recognised, not seen


def test_nasal_murmur_is_kept_and_labiodental_needs_frication():
    x = _vowel(1.0)
    t = np.arange(x.size) / RATE
    murmur = (0.15 * np.sin(2 * np.pi * 180 * t)).astype(np.float32)  # low, no formant energy
    x[4800:6400] = murmur[4800:6400]                                  # 0.30-0.40 s: /m/
    noise = np.random.default_rng(2).normal(0, 0.05, x.size).astype(np.float32)
    from scipy.signal import butter, lfilter

    b, a = butter(4, 3000 / (RATE / 2), btype="high")
    x[11200:12800] = lfilter(b, a, noise)[11200:12800].astype(np.float32)   # 0.70-0.80 s: /f/
    events = [LipEvent(0.30, 0.40, label="M"), LipEvent(0.70, 0.80, kind=EventKind.LABIODENTAL, label="F"),
              LipEvent(0.50, 0.58, kind=EventKind.LABIODENTAL, label="V")]
    kept = confirmed_by_acoustics(events, x, RATE)
    assert [(e.kind, e.start) for e in kept] == [(EventKind.BILABIAL, 0.30), (EventKind.LABIODENTAL, 0.70)]
