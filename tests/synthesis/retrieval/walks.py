"""Inputs the retrieval solver tests share: smooth, mouth-like feature walks, and the DP backends to run."""

from __future__ import annotations

import numpy as np

from vdub_studio.synthesis.retrieval import _dp

BACKENDS = ["numpy"] + (["numba"] if _dp.HAVE_NUMBA else [])


def _walk(rng, m, k, scale):
    """A mean-reverting random walk: mouth-like smooth features."""
    x = np.zeros((m, k))
    v = np.zeros(k)
    for t in range(1, m):
        v = 0.7 * v + rng.normal(size=k) * scale
        x[t] = 0.9 * x[t - 1] + v
    return x
