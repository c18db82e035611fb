"""The script-check benchmark's own pieces."""

from __future__ import annotations

import numpy as np
import pytest

from vdub_studio.bench import BENCHMARKS, load
from vdub_studio.bench.script_fit import degrade, recordings


def test_registered():
    assert BENCHMARKS["script-fit"] == "vdub_studio.bench.script_fit"
    assert callable(load("script-fit").run)


def test_noisy_condition_has_its_snr_and_repeats():
    t = np.arange(48000) / 48000
    x = (0.3 * np.sin(2 * np.pi * 220 * t)).astype(np.float32)
    y, rate = degrade(x, 48000, "noisy")
    snr = 10 * np.log10(np.mean(x.astype(np.float64) ** 2) / np.mean((y - x).astype(np.float64) ** 2))
    assert rate == 48000 and snr == pytest.approx(10.0, abs=0.3)
    assert np.array_equal(y, degrade(x, 48000, "noisy")[0])


def test_narrow_condition_is_8khz_and_keeps_the_length():
    x = np.random.default_rng(0).normal(0, 0.1, 44100).astype(np.float32)
    y, rate = degrade(x, 44100, "narrow")
    assert rate == 8000 and abs(y.size - 8000) <= 1
    with pytest.raises(ValueError, match="unknown condition"):
        degrade(x, 44100, "underwater")


def test_every_recording_with_a_script_is_used(testdata):
    recs = recordings(testdata)
    names = [n for n, _, _ in recs]
    assert len(names) == len(set(names)) == 8
    assert all(path.is_file() and script.strip() for _, path, script in recs)
