import numpy as np
import pytest

from vdub_studio.speech.align import Segment
from vdub_studio.speech.refine import acoustic_features, find_burst, refine_phones

RATE = 16000


def _harmonics(seconds, f0=120.0, top=3500.0, seed=0):
    t = np.arange(int(seconds * RATE)) / RATE
    rng = np.random.default_rng(seed)
    return sum(np.sin(2 * np.pi * k * f0 * t + rng.uniform(0, 6)) / k ** 0.5
               for k in range(1, int(top / f0) + 1)).astype(np.float32)


def _vowel_murmur_vowel():
    vowel = _harmonics(0.3) * 0.05
    murmur = _harmonics(0.2, top=350.0) * 0.1
    return np.concatenate([vowel, murmur, vowel])  # murmur 0.3-0.5 s


def test_murmur_edges_are_found():
    x = _vowel_murmur_vowel()
    phones = [Segment(0.0, 0.37, "AA"), Segment(0.37, 0.45, "M"), Segment(0.45, 0.8, "AA")]
    out = refine_phones(phones, x, RATE)
    assert [p.label for p in out] == ["AA", "M", "AA"]
    assert abs(out[1].start - 0.30) <= 0.015
    assert abs(out[1].end - 0.50) <= 0.015
    assert out[0].end == out[1].start and out[1].end == out[2].start
    assert out[0].start == 0.0 and out[2].end == 0.8


def test_refinement_leaves_other_phones_and_weak_evidence_alone():
    x = _harmonics(0.8) * 0.05  # no murmur at all
    phones = [Segment(0.0, 0.37, "AA"), Segment(0.37, 0.45, "M"), Segment(0.45, 0.8, "S")]
    assert refine_phones(phones, x, RATE) == tuple(phones)
    assert refine_phones([], x, RATE) == ()


def test_find_burst():
    x = np.random.default_rng(0).normal(0, 0.2, RATE).astype(np.float32)
    x[int(0.2 * RATE):int(0.3 * RATE)] *= 0.001
    feat = acoustic_features(x, RATE)
    assert find_burst(feat, 0.2, 0.35) == pytest.approx(0.3, abs=0.01)
    assert find_burst(feat, 0.5, 0.6) is None  # no closure: no burst
