"""Acoustic refinement of phone boundaries."""

from __future__ import annotations

import numpy as np


def refine_phones(phones, samples: np.ndarray, rate: int):
    return tuple(phones)
